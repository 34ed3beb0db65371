"""Road geometry of the shipped Warsaw map (lcil.sim.road)."""

import numpy as np
import pytest

from lcil.sim.mapfile import load_map


@pytest.fixture(scope="module")
def roadmap():
    return load_map()


def test_map_summary(roadmap):
    assert roadmap.bounds == (0.0, 0.0, 3000.0, 3200.0)
    assert roadmap.lane_width == 100.0
    assert set(roadmap.junctions) == {
        "swietokrzyska_marszalkowska",
        "swietokrzyska_krucza",
        "alley_krucza",
        "krucza_unnamed",
    }
    assert roadmap.roundabout.id == "roundabout"
    assert {s.name for s in roadmap.streets.values()} == {
        "Marszalkowska",
        "Krucza",
        "Swietokrzyska",
        "Alley of the Independence",
        "",
    }
    seg = roadmap.segments["krucza_centre"]
    assert seg.name == "Krucza" and seg.centreline.shape == (2, 2)


def test_lanes_right_hand_traffic(roadmap):
    west = roadmap.lane("alley_east:W")  # westbound drives on the north side (small y)
    east = roadmap.lane("alley_east:E")
    assert west.start[1] == 1950.0 and east.start[1] == 2050.0
    north = roadmap.lane("krucza_centre:N")  # northbound on the east side
    assert north.start[0] == 1650.0
    assert west.theta == pytest.approx(-np.pi / 2)
    # Lanes stop at the junction box edge (lane_width from the junction's centre).
    assert west.end[0] == pytest.approx(1700.0)
    with pytest.raises(KeyError, match="valid lanes"):
        roadmap.lane("alley_east:N")


@pytest.mark.parametrize(
    "xy,expected",
    [
        ((2000, 1950), True),  # westbound lane centre of the Alley
        ((2000, 1901), True),  # just inside the kerb
        ((2000, 1899), False),  # just outside
        ((1000, 1500), False),  # a block
        ((600, 2000), False),  # the roundabout's island
        ((600, 1800), True),  # on the ring
        ((740, 1860), True),  # on the ring, between two arms
        ((780, 1810), False),  # outside the ring, between two arms
        ((2360, 1950), False),  # past the Alley's dead end
        ((-1, 1950), False),  # off the map
        ((1600, 2800), True),  # T-junction
        ((1450, 2800), False),  # the T-junction's missing west arm
    ],
)
def test_on_road_points(roadmap, xy, expected):
    assert roadmap.on_road(np.array([xy], float))[0] == expected
    assert roadmap.on_road(np.array([xy, xy], float)).tolist() == [expected, expected]


def test_rounded_kerb_at_junction_corners(roadmap):
    # North-east corner of Alley × Krucza is (1700, 1900); kerb radius 70.
    corner_in = np.array([[1705.0, 1895.0]])  # inside the fillet
    block = np.array([[1760.0, 1840.0]])  # beyond the kerb's arc
    assert roadmap.on_road(corner_in)[0]
    assert not roadmap.on_road(block)[0]
    assert roadmap.locate(corner_in) == ["alley_krucza"]


def test_locate_tells_segments_junctions_and_roundabout_apart(roadmap):
    xy = np.array(
        [[2000, 1950], [1600, 2000], [1650, 1500], [600, 1800], [1000, 1500], [650, 400], [1650, 2300]], float
    )
    assert roadmap.locate(xy) == [
        "alley_east",
        "alley_krucza",
        "krucza_centre",
        "roundabout",
        None,
        "marszalkowska_north",
        "krucza_south",
    ]
    assert roadmap.street_name(xy) == [
        "Alley of the Independence",
        "Krucza × Alley of the Independence",
        "Krucza",
        "the roundabout",
        None,
        "Marszalkowska",
        "Krucza",
    ]
    labels = roadmap.labels(xy)
    assert labels.dtype.kind == "i" and labels[4] == -1
    assert [roadmap.element_ids[i] for i in labels if i >= 0] == [x for x in roadmap.locate(xy) if x]


def test_raster_lookup_matches_exact_geometry(roadmap):
    rng = np.random.default_rng(1)
    xy = rng.uniform([-20, -20], [3020, 3220], (200_000, 2))
    # and points hugging every boundary: kerbs, junction edges, the ring and the island
    edges = np.concatenate(
        [
            np.c_[rng.uniform(0, 3000, 20000), 1900 + rng.normal(0, 0.01, 20000)],
            np.c_[1700 + rng.normal(0, 0.01, 20000), rng.uniform(0, 3200, 20000)],
            600
            + 225.0 * np.c_[np.cos(a := rng.uniform(0, 6.3, 20000)), np.sin(a)]
            + rng.normal(0, 0.01, (20000, 2))
            + np.array([0, 1400]),
        ]
    )
    for pts in (xy, edges):
        fast = roadmap.labels(pts)
        exact = roadmap._classify_chunked(pts)
        np.testing.assert_array_equal(fast, exact)
    one = [roadmap.labels(p[None])[0] for p in edges[:2000:7]]
    np.testing.assert_array_equal(one, roadmap._classify_exact(edges[:2000:7]))


def test_nan_points_are_off_road(roadmap):
    assert not roadmap.on_road(np.array([[np.nan, 100.0], [100.0, np.nan]])).any()


def brute_ray(roadmap, p, a, max_range, h=0.05):
    t = np.arange(0, max_range + h, h)
    pts = p + t[:, None] * np.array([np.sin(a), np.cos(a)])
    on = roadmap._classify_exact(pts) >= 0
    off = np.flatnonzero(~on)
    return max_range if len(off) == 0 else min(t[off[0]], max_range)


def test_ray_distance_known_values(roadmap):
    p = np.array([[2000.0, 1950.0]])  # westbound lane centre, 50 px below the north kerb
    up, down = np.pi, 0.0  # θ = π points up the screen
    d = roadmap.ray_distance(p, np.array([up, down, -np.pi / 2]))
    np.testing.assert_allclose(d[0, :2], [50.0, 150.0], atol=1e-9)
    assert d[0, 2] == 500.0  # west along the Alley: capped at max_range
    assert roadmap.ray_distance(p, np.array([-np.pi / 2]), max_range=80.0)[0, 0] == 80.0
    # Eastwards the Alley ends at x = 2350.
    assert roadmap.ray_distance(p, np.array([np.pi / 2]))[0, 0] == pytest.approx(350.0)


def test_ray_distance_matches_marching(roadmap):
    rng = np.random.default_rng(2)
    cand = rng.uniform([0, 0], [3000, 3200], (6000, 2))
    pts = cand[roadmap.on_road(cand)][:60]
    angles = rng.uniform(-np.pi, np.pi, (len(pts), 8))
    got = roadmap.ray_distance(pts, angles, max_range=400.0)
    for i in range(len(pts)):
        for k in range(8):
            want = brute_ray(roadmap, pts[i], angles[i, k], 400.0)
            assert abs(got[i, k] - want) <= 0.06, (pts[i], angles[i, k], got[i, k], want)


def test_ray_distance_shapes_and_off_road(roadmap):
    pts = np.array([[2000.0, 1950.0], [1000.0, 1500.0]])
    d1 = roadmap.ray_distance(pts, np.arange(8) * np.pi / 4)
    d2 = roadmap.ray_distance(pts, np.tile(np.arange(8) * np.pi / 4, (2, 1)))
    assert d1.shape == (2, 8)
    np.testing.assert_array_equal(d1, d2)
    assert np.all(d1[1] == 0.0)  # off the road
    with pytest.raises(ValueError, match="angles"):
        roadmap.ray_distance(pts, np.zeros((3, 8)))


def test_ambiguous_area(roadmap):
    assert roadmap.ambiguous_area.junction == "swietokrzyska_marszalkowska"
    xy = np.array([[600, 1000], [800, 950], [650, 850], [1300, 950], [480, 800]], float)
    assert roadmap.in_ambiguous_area(xy).tolist() == [True, True, True, False, False]  # last: in the rect, off road


@pytest.mark.parametrize(
    "a,b,kind",
    [
        ("alley_east:W", "alley_centre:W", "straight"),
        ("alley_east:W", "krucza_centre:N", "right"),
        ("alley_east:W", "krucza_south:S", "left"),
        ("alley_east:W", "alley_east:E", "uturn"),
        ("alley_centre:W", "marszalkowska_centre:N", "exit1"),
        ("alley_centre:W", "alley_west:W", "exit2"),
        ("alley_centre:W", "marszalkowska_south:S", "exit3"),
        ("marszalkowska_centre:S", "alley_west:W", "exit1"),  # from the north, first exit is west
        ("krucza_far_south:N", "unnamed_east:E", "right"),
    ],
)
def test_manoeuvre(roadmap, a, b, kind):
    assert roadmap.manoeuvre(a, b) == kind


def test_manoeuvre_rejects_lanes_that_do_not_meet(roadmap):
    with pytest.raises(ValueError, match="does not start where"):
        roadmap.manoeuvre("alley_east:W", "krucza_north:N")
    with pytest.raises(ValueError, match="dead end"):
        roadmap.manoeuvre("alley_east:E", "alley_east:W")
