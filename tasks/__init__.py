"""Controller software that runs on the simulated CPUs (plain Python, no simulator imports)."""
