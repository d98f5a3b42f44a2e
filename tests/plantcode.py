"""Task code used by the plant tests."""


class ConstantThrust:
    """Writes the same command under ``key`` every job."""

    def __init__(self, thrust=(600.0, 300.0, -100.0), key="thrusters"):
        self.thrust = tuple(thrust)
        self.key = key

    def step(self, t, inputs):
        return {self.key: self.thrust}
