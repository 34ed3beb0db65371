"""The one outcome rule (lcil.sim.outcome), shared by the batched rollout and the env."""

import numpy as np

from lcil.sim.outcome import COLLISION, OFF_ROAD, OUTCOMES, RUNNING, SUCCESS, TIMEOUT, judge

L = 100.0


def test_precedence_collision_success_off_road_timeout():
    arc = np.array([100.0, 100.0, 50.0, 50.0, 50.0, 100.0, 50.0])
    on_road = np.array([True, False, False, True, True, True, False])
    collision = np.array([False, False, False, False, True, True, True])
    v = judge(arc, L, on_road, 10, 100, collision)
    assert v.code.tolist() == [SUCCESS, SUCCESS, OFF_ROAD, RUNNING, COLLISION, COLLISION, COLLISION]
    # off the road without success; a collision off the road is both (the env penalises twice)
    assert v.off_road.tolist() == [False, False, True, False, False, False, True]
    assert v.ended.tolist() == [True, True, True, False, True, True, True]
    late = judge(arc, L, on_road, 100, 100, collision)  # the last step: whoever still runs times out
    assert late.code.tolist() == [SUCCESS, SUCCESS, OFF_ROAD, TIMEOUT, COLLISION, COLLISION, COLLISION]
    assert [OUTCOMES[c] for c in late.code[:4]] == ["success", "success", "off_road", "timeout"]


def test_end_tolerance_and_no_traffic():
    v = judge(np.array([L - 1e-10, L - 1e-6]), L, np.array([True, True]), 1, 5)
    assert v.code.tolist() == [SUCCESS, RUNNING]
    assert judge(np.array([L]), L, np.array([False]), 1, 5, None).code.tolist() == [SUCCESS]


def test_scalars_broadcast_for_one_car():
    v = judge(3.0, L, np.array([False]), 1, 5, False)
    assert v.code.tolist() == [OFF_ROAD] and v.off_road.tolist() == [True]
    v = judge(L, L, np.array([False]), 1, 5, True)
    assert v.code.tolist() == [COLLISION] and v.off_road.tolist() == [True]
