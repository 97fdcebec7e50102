"""A one-line progress bar on stderr for long work (shown on a TTY only, at most five times a second)."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable


class ProgressBar:
    """Progress of ``done`` out of ``total`` units (simulated seconds, sweep points, ...).

    ``text(done, rate, eta_s)`` formats what follows the bar; ``rate`` counts units per wall second since the
    bar started, from ``start`` (a resumed sweep starts above 0).
    """

    def __init__(self, total: float, enabled: bool, text: Callable[[float, float, float], str], start: float = 0.0):
        self.total, self.start, self.done = total, start, start
        self.enabled = enabled and total > 0
        self.text = text
        self.t0 = time.perf_counter()
        self.last = 0.0

    def update(self, done: float) -> None:
        self.done = done
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.last < 0.2 and done < self.total:
            return
        self.last = now
        wall = now - self.t0
        rate = (done - self.start) / wall if wall > 0 else 0.0
        eta = (self.total - done) / rate if rate > 0 else float("nan")
        frac = min(done / self.total, 1.0)
        sys.stderr.write(f"\r  [{'#' * int(30 * frac):<30}] {self.text(done, rate, eta)} ")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()
