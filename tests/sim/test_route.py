"""Reference paths of the behaviours' routes (lcil.sim.route, via Behavior.path)."""

import numpy as np
import pytest

from lcil.sim.dynamics import MIN_TURN_RADIUS, wrap_angle
from lcil.sim.mapfile import load_map
from lcil.sim.route import END_MARGIN, SPACING, ReferencePath, RouteError
from lcil.world.behaviors import BEHAVIORS

IDS = list(BEHAVIORS)


@pytest.fixture(scope="module")
def roadmap():
    return load_map()


@pytest.mark.parametrize("bid", IDS)
def test_path_is_smooth_and_wide_enough(bid):
    p = BEHAVIORS[bid].path()
    assert p.points.shape == (len(p.s), 2) and p.headings.shape == p.s.shape
    gaps = np.hypot(*np.diff(p.points, axis=0).T)
    assert gaps.max() <= SPACING + 1e-9
    assert p.s[-1] == pytest.approx(p.length) and p.length == pytest.approx(gaps.sum(), rel=1e-4)
    # Continuous heading, and no arc tighter than 100 px (the car manages 86.6 px).
    assert np.abs(wrap_angle(np.diff(p.headings))).max() < SPACING / 100.0 + 1e-9
    assert np.abs(p.curvature).max() <= 1 / 100.0
    assert np.abs(p.curvature).max() * MIN_TURN_RADIUS * 1.15 < 1.0


@pytest.mark.parametrize("bid", IDS)
def test_path_stays_well_inside_the_road(bid, roadmap):
    p = BEHAVIORS[bid].path()
    assert roadmap.on_road(p.points).all()
    inner = (p.s > 60.0) & (p.s < p.length - 60.0)  # away from the entry / exit edges
    angles = np.arange(32) * 2 * np.pi / 32
    clearance = roadmap.ray_distance(p.points[inner], angles).min(axis=1)
    assert clearance.min() >= 35.0  # the starts' ±20 px lateral offset stays on the road


@pytest.mark.parametrize("bid", IDS)
def test_path_starts_at_entry_and_ends_at_exit(bid, roadmap):
    b = BEHAVIORS[bid]
    p = b.path()
    first, last = roadmap.lane(b.route[0]), roadmap.lane(b.route[-1])
    np.testing.assert_allclose(p.points[0], first.start)
    assert p.headings[0] == pytest.approx(first.theta)
    gap = END_MARGIN if roadmap.nodes[last.to_node].kind == "end" else 0.0
    np.testing.assert_allclose(p.points[-1], last.end - gap * last.direction, atol=1e-9)
    assert abs(wrap_angle(p.headings[-1] - last.theta)) < 1e-9


def test_uturn_bulb_swings_into_the_junction_arms(roadmap):
    p = BEHAVIORS["multi/uturn_at_krucza"].path()
    c = np.array(roadmap.junctions["alley_krucza"].at)
    near = np.hypot(*(p.points - c).T) < 200
    box = roadmap.lane_width
    pts = p.points[near]
    assert (pts[:, 1] < c[1] - box).any()  # into Krucza's north arm
    assert (pts[:, 1] > c[1] + box).any()  # into its south arm
    assert (pts[:, 0] < c[0] - box).any()  # into the Alley's west arm
    # and it turns through 180 degrees overall
    assert abs(wrap_angle(p.headings[-1] - p.headings[0])) == pytest.approx(np.pi)


def test_roundabout_is_driven_counter_clockwise(roadmap):
    p = BEHAVIORS["multi/roundabout_second_exit"].path()
    c = np.array(roadmap.roundabout.centre)
    ring = np.isclose(p.curvature, 1.0 / roadmap.roundabout.lane_radius)
    assert np.allclose(np.hypot(*(p.points[ring] - c).T), roadmap.roundabout.lane_radius)
    ang = np.unwrap(np.arctan2(-(p.points[ring, 1] - c[1]), p.points[ring, 0] - c[0]))  # math angle, y up
    assert ang[-1] - ang[0] > np.pi / 2  # counter-clockwise on the screen
    assert (p.curvature[ring] > 0).all()  # a left turn all the way round


def test_project_on_and_off_the_path():
    p = BEHAVIORS["composite/u_shape"].path()
    rng = np.random.default_rng(0)
    s = rng.uniform(1.0, p.length - 1.0, 500)
    lat = rng.uniform(-30.0, 30.0, 500)
    pose = p.pose_at(s, lat)
    s2, lat2, h2 = p.project(pose[:, :2])
    np.testing.assert_allclose(s2, s, atol=0.1)  # pose_at interpolates the 2 px samples
    np.testing.assert_allclose(lat2, lat, atol=0.05)
    np.testing.assert_allclose(wrap_angle(h2 - pose[:, 2]), 0.0, atol=0.02)
    # Windowed search around the previous arc length agrees near the path.
    s3, lat3, _ = p.project(pose[:, :2], near_s=np.maximum(s - 5.0, 0.0))
    # (on the 2 px polyline, up to lateral × SPACING / (2 × radius) off along the path)
    np.testing.assert_allclose(s3, s, atol=30 * SPACING / (2 * 120.0) + 0.02)
    np.testing.assert_allclose(lat3, lat, atol=0.05)


def test_lateral_offset_is_positive_to_the_left():
    p = BEHAVIORS["multi/straight_to_roundabout"].path()  # westbound: left is south (+y)
    _, lat, h = p.project(np.array([[2000.0, 1960.0]]))
    assert lat[0] == pytest.approx(10.0) and h[0] == pytest.approx(-np.pi / 2)


def test_progress_is_clamped_and_monotone():
    p = BEHAVIORS["multi/left_at_krucza"].path()
    prog = p.progress(p.points)
    assert prog[0] == 0.0 and prog[-1] == 1.0
    assert np.all(np.diff(prog) > 0)
    d0 = np.array([np.sin(p.headings[0]), np.cos(p.headings[0])])
    d1 = np.array([np.sin(p.headings[-1]), np.cos(p.headings[-1])])
    assert p.progress((p.points[0] - 10 * d0)[None])[0] == 0.0
    assert p.progress((p.points[-1] + 10 * d1)[None])[0] == 1.0
    assert p.progress((p.points[-1] + 10 * d1)[None], near_s=[p.length - 4.0])[0] == 1.0


def test_pose_at_heading_follows_the_path():
    p = BEHAVIORS["multi/right_at_krucza"].path()
    pose = p.pose_at(p.s)
    np.testing.assert_allclose(pose[:, :2], p.points, atol=1e-9)
    np.testing.assert_allclose(wrap_angle(pose[:, 2] - p.headings), 0.0, atol=1e-9)


def test_paths_are_cached_per_map(roadmap):
    b = BEHAVIORS["multi/right_at_krucza"]
    assert b.path() is b.path(roadmap) is ReferencePath.for_route(b.route, roadmap)


def test_bad_routes(roadmap):
    with pytest.raises(RouteError, match="does not start where"):
        ReferencePath.for_route(("alley_east:W", "swietokrzyska_east:W"), roadmap)
    with pytest.raises(RouteError, match="dead end"):
        ReferencePath.for_route(("alley_east:E", "alley_east:W"), roadmap)
    with pytest.raises(KeyError, match="unknown lane"):
        ReferencePath.for_route(("alley_east:X",), roadmap)
