"""Progress of a long job that people watch: a bar on a terminal, plain lines in a log.

`Progress(total, desc, unit)` counts units of work (runs, rounds, epochs). On a terminal
it draws a tqdm bar with the rate and the time left; anywhere else (a log file, `nohup`, a
cluster job, CI) it writes one line per finished unit, with the elapsed time and the time
left, so a log reads top to bottom. `log=None` silences it (`--quiet`). Units may weigh
differently (a long run counts more than a short one): the time left is extrapolated from
the weight done so far.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

from tqdm.auto import tqdm


def duration(seconds: float) -> str:
    """`42 s`, `3 min 05 s`, `2 h 10 min`."""
    s = int(round(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


class Progress:
    """Counts finished units of a job of `total` (see the module docstring)."""

    def __init__(
        self,
        total: int,
        desc: str,
        unit: str = "run",
        log: Callable[[str], None] | None = print,
        bar: bool | None = None,
        total_weight: float | None = None,
    ) -> None:
        self.total, self.desc, self.unit, self.log = int(total), desc, unit, log
        self.total_weight = float(total if total_weight is None else total_weight)
        self.done, self.done_weight = 0, 0.0
        self.t0 = time.perf_counter()
        show = (sys.stderr.isatty() if bar is None else bar) and log is not None
        self.bar = tqdm(total=self.total, desc=desc, unit=unit, disable=not show) if show else None

    def left(self) -> float | None:
        """Seconds left, extrapolated from the weight done so far (None before any)."""
        if self.done_weight <= 0:
            return None
        elapsed = time.perf_counter() - self.t0
        return elapsed * max(0.0, self.total_weight - self.done_weight) / self.done_weight

    def line(self, what: str) -> str:
        """`[3/10] <what> (1 min 05 s elapsed, ~2 min 10 s left)`."""
        left = self.left()
        tail = f"{duration(time.perf_counter() - self.t0)} elapsed"
        if self.done < self.total and left is not None:
            tail += f", ~{duration(left)} left"
        return f"[{self.done}/{self.total}] {what} ({tail})"

    def step(self, what: str, weight: float = 1.0) -> None:
        """One unit finished: `what` says which."""
        self.done += 1
        self.done_weight += weight
        if self.bar is not None:
            self.bar.set_postfix_str(what[:40])
            self.bar.update(1)
        elif self.log is not None:
            self.log(self.line(what))

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
