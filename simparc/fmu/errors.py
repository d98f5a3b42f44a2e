"""The run-time fault of an FMU: one line naming the FMU, the virtual time and the FMI status."""

from __future__ import annotations

from ..errors import PlantError, seconds_text

__all__ = ["FMUError"]


class FMUError(PlantError):
    """An FMU failed during a run at virtual time ``t_ns``: an FMI call returned an error status
    (``Discard``, ``Error``, ``Fatal``) or a non-finite value, or asked to terminate.

    Like a lost co-simulation peer it stops the run with what was simulated, marked incomplete;
    the CLI exits with status 3. ``fmu`` is the FMU's file name."""

    kind = "fmu"

    def __init__(self, t_ns: int, message: str, fmu: str = "the FMU"):
        self.fmu = fmu
        super().__init__(t_ns, message)

    def __reduce__(self) -> tuple:  # picklable (a study's worker sends it to its parent)
        return (type(self), (self.t_ns, self.message, self.fmu))

    def describe(self) -> str:
        return f"FMU {self.fmu} at t = {seconds_text(self.t_ns)} s: {self.message}"
