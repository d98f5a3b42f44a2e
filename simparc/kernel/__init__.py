"""The timing kernel: a discrete-event model of CPUs, interrupts, buses and devices on SimPy.

One virtual clock in integer nanoseconds (``env.now``). Components are dispatchers that react to
events; a running job's completion is a single pending timeout that is invalidated, not waited
out, when the job is preempted.
"""
