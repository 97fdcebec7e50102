"""Error types shared by every boompump subsystem.

`InputError` is raised at the edge (file loading, command-line parsing) for bad user input.
Its message is one line that names the offending field and says what is allowed; the CLI
prints it and exits with status 2, without a traceback.

`OutputError` is raised when a result cannot be written although its location was checked before the run (a full
disk, a permission changed meanwhile): one line; the CLI exits with status 1, and the previous results under that
name stay intact (every write is atomic).

`SimulationDiverged` is raised when an integration stops making physical sense (NaN,
runaway energy); it carries the simulated time at which that was detected.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad user input: a one-line message naming the field and what is allowed."""


class OutputError(RuntimeError):
    """A result could not be written (one line naming the file and the system's reason)."""


class RunIncomplete(RuntimeError):
    """A study could not finish because one of its runs did not (diverged): one line; the CLI exits with status 1."""


class SimulationDiverged(RuntimeError):
    """A simulation produced non-finite or runaway values.

    Parameters
    ----------
    time_s : float
        Simulated time at which the divergence was detected, s.
    what : str
        What went wrong.
    hint : str
        What to try instead.
    """

    def __init__(self, time_s: float, what: str, hint: str = "try a smaller time step or another integrator"):
        self.time_s = float(time_s)
        self.what = what
        self.hint = hint
        super().__init__(f"simulation diverged at t = {self.time_s:.4f} s: {what}; {hint}")
