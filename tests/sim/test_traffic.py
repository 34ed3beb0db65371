"""NPC traffic: spec validation, kinematic motion along a reference path, collision test."""

from __future__ import annotations

import numpy as np
import pytest

from lcil.sim.mapfile import load_map
from lcil.sim.route import ReferencePath
from lcil.sim.traffic import (
    CAR_LENGTH,
    COLLISION_DISTANCE,
    NPCSpec,
    Traffic,
    TrafficError,
    parse_traffic,
    random_specs,
)
from lcil.world.behaviors import BEHAVIORS, get_behavior


@pytest.fixture(scope="module")
def path_for():
    roadmap = load_map()
    cache: dict[str, ReferencePath] = {}

    def get(bid: str) -> ReferencePath:
        if bid not in cache:
            cache[bid] = get_behavior(bid).path(roadmap)
        return cache[bid]

    return get


def test_parse_traffic_forms():
    assert parse_traffic(None) == 0
    assert parse_traffic(3) == 3
    specs = parse_traffic([{"behavior": "multi/left_at_krucza", "speed": 4.0}, NPCSpec("composite/u_shape")])
    assert specs == (NPCSpec("multi/left_at_krucza", 4.0, 0.0), NPCSpec("composite/u_shape"))


@pytest.mark.parametrize(
    "bad, msg",
    [
        (-1, ">= 0"),
        (True, "bool"),
        ("cars", "got str"),
        ([{"speed": 3.0}], r"traffic\[0\]: expected keys"),
        ([{"behavior": "x", "colour": "red"}], r"traffic\[0\]: expected keys"),
        ([NPCSpec("x", speed=0.0)], r"traffic\[0\]\.speed"),
        ([NPCSpec("x", start=float("nan"))], r"traffic\[0\]\.start"),
        ([3], r"traffic\[0\]: expected an NPCSpec"),
    ],
)
def test_parse_traffic_errors(bad, msg):
    with pytest.raises(TrafficError, match=msg):
        parse_traffic(bad)


def test_npc_moves_at_its_speed_along_the_path_and_leaves(path_for):
    bid = "multi/straight_to_roundabout"
    path = path_for(bid)
    spec = NPCSpec(bid, speed=5.0, start=10.0)
    horizon = int(path.length // 5.0) + 20
    tr = Traffic.build([spec], path_for, horizon)
    xy = tr.states[0, :, :2].astype(np.float64)
    # Each step moves 5 px of arc length; on a polyline the chord is at most that.
    step_len = np.hypot(*np.diff(xy, axis=0).T)
    active = tr.active[0]
    assert np.all(step_len[active[1:]] <= 5.0 + 1e-3)
    assert np.median(step_len[active[1:]]) == pytest.approx(5.0, abs=0.05)
    # Positions lie on the path: projecting gives the expected arc length.
    s, lat, _ = path.project(xy[:5])
    np.testing.assert_allclose(s, 10.0 + 5.0 * np.arange(5), atol=0.5)
    np.testing.assert_allclose(lat, 0.0, atol=0.5)
    # Active while on the route, gone after its end.
    assert active[0] and not active[-1]
    last = int(np.flatnonzero(active)[-1])
    assert 10.0 + 5.0 * last <= path.length < 10.0 + 5.0 * (last + 1)
    assert len(tr.at(0)) == 1 and len(tr.at(horizon)) == 0


def test_collision_distance(path_for):
    bid = "multi/left_at_krucza"
    tr = Traffic.build([NPCSpec(bid, speed=2.0, start=100.0)], path_for, 50)
    x, y = tr.states[0, 7, :2].astype(np.float64)
    assert tr.collides(np.array([x, y]), 7)
    assert tr.collides(np.array([x + 0.9 * COLLISION_DISTANCE, y]), 7)
    assert not tr.collides(np.array([x + 1.1 * COLLISION_DISTANCE, y]), 7)
    assert not Traffic.empty().collides(np.array([x, y]), 7)
    # A gone NPC can no longer be hit.
    gone = Traffic.build([NPCSpec(bid, speed=1e4, start=0.0)], path_for, 5)
    assert not gone.collides(gone.states[0, 3, :2].astype(np.float64), 3)


def test_random_specs_keep_clear_of_the_ego_and_are_seeded(path_for):
    ids = list(BEHAVIORS)
    ego = path_for("multi/left_at_krucza").pose_at(np.array([50.0]))[0, :2]
    a = random_specs(6, np.random.default_rng(3), ids, path_for, ego)
    b = random_specs(6, np.random.default_rng(3), ids, path_for, ego)
    assert a == b and len(a) == 6
    tr = Traffic.build(a, path_for, 1)
    d = np.hypot(*(tr.states[:, 0, :2] - ego).T)
    assert np.all(d >= 3 * CAR_LENGTH - 1e-3)
    assert all(s.behavior in BEHAVIORS for s in a)
