"""The outcome rule: after a step, has each car succeeded, left the road, hit an NPC or run out of time?

One rule for every simulator of the car: the batched `lcil.sim.rollout.rollout` and the
Gymnasium env `lcil/Warsaw-v0` (`lcil.envs.warsaw`) both call `judge` after each step, so
the same car from the same start with the same actions ends the same way in both.

In order of precedence, a car after its `steps`-th step

1. **collides** (`"collision"`) when it touched an NPC car (only the env has traffic);
2. **succeeds** (`"success"`) when it has completed its route: its arc length along the
   reference path reached the path's end (to `END_TOLERANCE`). Completing the route wins
   over being off the road: the path ends on the road, but a car may cut the last corner;
3. goes **off the road** (`"off_road"`) when it is off the road or off the map;
4. **times out** (`"timeout"`) when it has used its `limit` steps;
5. is still running otherwise.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: Outcomes of a car, indexed by `Judgement.code`.
OUTCOMES = ("success", "off_road", "timeout", "collision")
SUCCESS, OFF_ROAD, TIMEOUT, COLLISION = range(len(OUTCOMES))
#: `Judgement.code` of a car that goes on driving.
RUNNING = -1
#: A car has completed its route when its arc length is within this of the path's length (px).
END_TOLERANCE = 1e-9


class Judgement(NamedTuple):
    """The rule's verdict on N cars after one step."""

    code: np.ndarray
    """(N,) int: index into `OUTCOMES`, or `RUNNING`"""
    off_road: np.ndarray
    """(N,) bool: off the road (or the map) without success; a collision off the road is
    both (its outcome is "collision"; the env penalises it twice)"""

    @property
    def ended(self) -> np.ndarray:
        """(N,) bool: the car stops here."""
        ended: np.ndarray = self.code != RUNNING
        return ended


def judge(
    arc: np.ndarray, length: float, on_road: np.ndarray, steps: int, limit: int, collision: np.ndarray | None = None
) -> Judgement:
    """Apply the rule (module docstring) to N cars after their `steps`-th step.

    `arc` (N,) px along the reference path of length `length`; `on_road` (N,) bool (False
    off the map too); `limit` the step limit; `collision` (N,) bool, None for no traffic.
    `arc` and `collision` may be scalars (the env's one car): they broadcast to `on_road`.
    """
    success = np.asarray(arc) >= length - END_TOLERANCE
    if collision is not None:
        success = success & ~np.asarray(collision, dtype=bool)
    off_road = ~success & ~np.asarray(on_road, dtype=bool)
    code = np.where(success, SUCCESS, np.where(off_road, OFF_ROAD, TIMEOUT if steps >= limit else RUNNING))
    if collision is not None:
        code = np.where(collision, COLLISION, code)
    return Judgement(code, off_road)
