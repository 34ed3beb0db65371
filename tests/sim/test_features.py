"""Feature functions: pose, beams (relative to the heading), user callables and their bounds."""

from __future__ import annotations

import numpy as np
import pytest

from lcil.sim.features import (
    BEAM_MAX_RANGE,
    BeamFeatures,
    CallableFeatures,
    FeatureError,
    PoseFeatures,
    custom,
    make_features,
)
from lcil.sim.mapfile import load_map
from lcil.world.behaviors import BEHAVIORS


@pytest.fixture(scope="module")
def roadmap():
    return load_map()


def _lane_state(roadmap, heading_offset: float = 0.0) -> np.ndarray:
    """A car on the middle of a straight lane (the Alley westbound, east of Krucza)."""
    path = BEHAVIORS["multi/straight_to_roundabout"].path(roadmap)
    x, y, th = path.pose_at(np.array([200.0]))[0]
    return np.array([[x, y, th + heading_offset, 7.0]], np.float32)


def test_pose_is_the_state_within_map_bounds(roadmap):
    f = make_features("pose")
    s = _lane_state(roadmap)
    out = f(s, roadmap)
    assert out.dtype == np.float32 and out.shape == (1, 4)
    np.testing.assert_array_equal(out, s)
    assert out is not s  # a copy: later steps never alias earlier observations
    low, high = f.bounds(roadmap)
    np.testing.assert_allclose(low[:2], np.asarray(roadmap.bounds, np.float32)[:2])
    np.testing.assert_allclose(high[:2], np.asarray(roadmap.bounds, np.float32)[2:])
    np.testing.assert_allclose([low[2], high[2], low[3], high[3]], [-np.pi, np.pi, 0, 20], rtol=1e-6)


def test_beams_shape_bounds_and_speed(roadmap):
    f = make_features("beams")
    s = _lane_state(roadmap)
    out = f(s, roadmap)
    assert out.shape == (1, 9) and out.dtype == np.float32
    assert out[0, 8] == pytest.approx(7.0)
    low, high = f.bounds(roadmap)
    assert np.all((out[0] >= low) & (out[0] <= high))
    assert np.all(high[:8] == BEAM_MAX_RANGE) and high[8] == 20


def test_beams_are_relative_to_the_heading(roadmap):
    """Turning the car by +90° (left) shifts every beam by two places: beam k then points
    where beam k + 2 pointed before."""
    f = BeamFeatures()
    b0 = f(_lane_state(roadmap), roadmap)[0, :8]
    b90 = f(_lane_state(roadmap, np.pi / 2), roadmap)[0, :8]
    np.testing.assert_allclose(b90, np.roll(b0, -2), atol=1e-3)
    # Across a straight two-way street the side beams span the road: 2 lanes wide.
    assert b0[2] + b0[6] == pytest.approx(2 * roadmap.lane_width, abs=2.0)
    # Straight ahead, a long way along the street; sideways, far less.
    assert b0[0] > 3 * max(b0[2], b0[6])


def test_beams_batch_equals_rows(roadmap):
    f = BeamFeatures()
    s = np.vstack([_lane_state(roadmap), _lane_state(roadmap, 1.0), _lane_state(roadmap, -2.0)])
    batch = f(s, roadmap)
    rows = np.vstack([f(s[i : i + 1], roadmap) for i in range(3)])
    np.testing.assert_array_equal(batch, rows)


def test_callable_inferred_size_and_unbounded(roadmap):
    def speed_and_heading(states, rm):
        return np.stack([states[:, 3], np.cos(states[:, 2]), np.sin(states[:, 2])], axis=1)

    f = make_features(speed_and_heading)
    assert isinstance(f, CallableFeatures) and f.name == "speed_and_heading"
    low, high = f.bounds(roadmap)
    assert low.shape == high.shape == (3,)
    assert np.all(np.isneginf(low)) and np.all(np.isposinf(high))
    out = f(_lane_state(roadmap), roadmap)
    assert out.shape == (1, 3) and out.dtype == np.float32


def test_callable_declared_bounds(roadmap):
    f = custom(lambda s, rm: s[:, 3:4] / 20.0, low=0.0, high=[1.0], name="speed01")
    low, high = f.bounds(roadmap)
    np.testing.assert_array_equal(low, [0.0])
    np.testing.assert_array_equal(high, [1.0])
    with pytest.raises(FeatureError, match="high must be a scalar or"):
        custom(lambda s, rm: s[:, :2], high=[1.0, 2.0, 3.0]).bounds(roadmap)
    with pytest.raises(FeatureError, match="low > high"):
        custom(lambda s, rm: s[:, :1], low=1.0, high=0.0).bounds(roadmap)


def test_bad_feature_specs(roadmap):
    with pytest.raises(FeatureError, match=r"unknown features 'lidar'.*beams.*pose"):
        make_features("lidar")
    with pytest.raises(FeatureError, match="got int"):
        make_features(3)
    with pytest.raises(FeatureError, match=r"must return an \(N, K\) array"):
        make_features(lambda s, rm: s[:, 0]).bounds(roadmap)  # 1-D output
    with pytest.raises(FeatureError, match="failed on a"):
        make_features(lambda s, rm: 1 / 0).bounds(roadmap)
    assert isinstance(make_features(PoseFeatures()), PoseFeatures)
