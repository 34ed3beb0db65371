"""The expert, its demonstrations and `lcil world` (lcil.world.expert, .starts, .demonstrations, .overlap)."""

import pickle
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import lcil.world.expert
from lcil.cli import app
from lcil.sim.mapfile import load_map
from lcil.world.behaviors import BEHAVIORS, UnknownBehaviorError
from lcil.world.demonstrations import load_demonstrations, save_demonstrations
from lcil.world.expert import Expert, ExpertConfig, ExpertFailure, Trajectory, demonstrate
from lcil.world.overlap import approach_overlap
from lcil.world.starts import behavior_rng, sample_starts

IDS = list(BEHAVIORS)
SEEDS = (0, 1, 2)
KRUCZA = ["multi/straight_to_roundabout", "multi/right_at_krucza", "multi/left_at_krucza", "multi/uturn_at_krucza"]
#: The thesis's trajectory lengths (§7.2.3), steps.
LENGTHS = {
    "multi": (200, 500),
    "composite": (600, 1200),
    "ambiguous": (600, 800),
    # the recombination split's two-junction routes (not the thesis's): composite-like lengths
    "recombination": (550, 800),
    "recombined": (600, 800),
    # the transfer split's one-junction routes: a 1000 px approach and one exit
    "transfer": (200, 500),
    "transferred": (200, 500),
}


class _SharedDemonstrations:
    """{(behaviour, seed): demonstrate(behaviour, 100, seed)}, each driven when a test first asks
    for it and once for all xdist workers (`built_once`: pickled, so read back bit for bit)."""

    def __init__(self, built_once):
        self._built_once = built_once
        self._read: dict[tuple[str, int], list[Trajectory]] = {}

    def __getitem__(self, key: tuple[str, int]) -> list[Trajectory]:
        if key not in self._read:
            bid, seed = key

            def drive(folder: Path) -> Path:
                path = folder / "trajectories.pkl"
                path.write_bytes(pickle.dumps(demonstrate(bid, 100, seed)))
                return path

            path = self._built_once(f"demonstrations-{bid.replace('/', '-')}-{seed}", drive)
            self._read[key] = pickle.loads(path.read_bytes())
        return self._read[key]


@pytest.fixture(scope="module")
def demos(built_once):
    """The thesis's demonstration set for three seeds: {(behaviour, seed): trajectories}."""
    return _SharedDemonstrations(built_once)


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("bid", IDS)
def test_every_start_succeeds(demos, bid, seed):
    trajs = demos[bid, seed]  # demonstrate raises ExpertFailure on any failed start
    assert len(trajs) == 100
    assert all(t.success and t.behavior == bid for t in trajs)
    roadmap = load_map()
    path = BEHAVIORS[bid].path()
    states = np.concatenate([t.states for t in trajs])
    assert roadmap.on_road(states[:, :2]).all()
    for t in trajs:  # the last recorded state is one step short of the route's end
        assert path.progress(t.states[-1:, :2])[0] >= 1.0 - 6.0 / path.length


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("bid", IDS)
def test_mean_length_within_the_thesis_range(demos, bid, seed):
    lo, hi = LENGTHS[BEHAVIORS[bid].collection]
    lengths = np.array([len(t) for t in demos[bid, seed]])
    assert lo <= lengths.mean() <= hi
    if BEHAVIORS[bid].collection == "multi":  # "from 200 to 500 steps", each of them
        assert lo <= lengths.min() and lengths.max() <= hi


def test_trajectory_arrays(demos):
    t = demos[IDS[0], 0][0]
    assert isinstance(t, Trajectory)
    assert t.states.dtype == np.float32 and t.actions.dtype == np.float32
    assert t.states.shape == (len(t), 4) and t.actions.shape == (len(t), 2)
    acts = np.concatenate([t.actions for t in demos[IDS[6], 0]])
    assert acts.min() >= -1.0 and acts.max() <= 1.0
    assert np.all(np.concatenate([t.states[:, 3] for t in demos[IDS[6], 0]]) <= ExpertConfig().cruise_speed + 1e-6)


def test_same_seed_same_trajectories_bit_for_bit(demos):
    for bid in ("multi/uturn_at_krucza", "ambiguous/second_left"):
        again = demonstrate(bid, 100, 1)
        for a, b in zip(again, demos[bid, 1]):
            assert np.array_equal(a.states, b.states) and np.array_equal(a.actions, b.actions)
        other = demos[bid, 2]
        assert not np.array_equal(again[0].states[0], other[0].states[0])
    # Behaviours draw their own starts: the four Krucza behaviours do not share them.
    firsts = {tuple(demos[b, 0][0].states[0]) for b in KRUCZA}
    assert len(firsts) == 4


def test_starts_follow_the_thesis_distribution():
    bid = "composite/second_right"
    starts = sample_starts(BEHAVIORS[bid], 4000, np.random.default_rng(3))
    path = BEHAVIORS[bid].path()
    s, lat, h = path.project(starts[:, :2].astype(np.float64))
    assert starts.dtype == np.float32 and np.all(starts[:, 3] == 0.0)
    np.testing.assert_allclose(lat, np.round(lat), atol=1e-3)  # integer pixels
    np.testing.assert_allclose(s, np.round(s), atol=1e-3)
    assert set(np.round(lat).astype(int)) == set(range(-20, 21))
    assert set(np.round(s).astype(int)) == set(range(151))
    np.testing.assert_allclose(starts[:, 2], h, atol=1e-6)  # along the lane


def test_starts_take_a_behavior_and_the_expert_module_offers_them():
    b = BEHAVIORS["multi/uturn_at_krucza"]
    with pytest.raises(TypeError, match="get_behavior"):
        sample_starts(b.id, 3, np.random.default_rng(0))
    with pytest.raises(TypeError, match="get_behavior"):
        behavior_rng(b.id, 0)
    assert lcil.world.expert.sample_starts is sample_starts and lcil.world.expert.behavior_rng is behavior_rng
    # demonstrate's starts are sample_starts on behavior_rng's stream
    first = np.stack([t.states[0] for t in demonstrate(b, 5, 4)])
    np.testing.assert_array_equal(first, sample_starts(b, 5, behavior_rng(b, 4)))


def test_expert_is_a_pure_vectorised_function_of_the_state():
    e = Expert("multi/roundabout_first_exit")
    rng = np.random.default_rng(4)
    roadmap = load_map()
    pts = rng.uniform([0, 0], [3000, 3200], (3000, 2))
    pts = pts[roadmap.on_road(pts)][:300]
    states = np.c_[pts, rng.uniform(-np.pi, np.pi, len(pts)), rng.uniform(0, 20, len(pts))].astype(np.float32)
    a = e.act(states)
    assert a.shape == (len(states), 2) and a.dtype == np.float32
    assert np.all(np.abs(a) <= 1.0) and np.all(np.isfinite(a))
    np.testing.assert_array_equal(a, e.act(states, sentences=["anything"] * len(states)))
    one = np.concatenate([e.act(states[i : i + 1]) for i in range(0, 300, 30)])
    np.testing.assert_array_equal(one, a[::30])
    # Off its lane to the left, it steers right; stopped, it accelerates.
    path = e.path
    pose = path.pose_at(np.array([200.0]), 15.0)
    a = e.act(np.c_[pose, [0.0]])
    assert a[0, 1] < 0 and a[0, 0] > 0


def test_a_failing_expert_raises():
    with pytest.raises(ExpertFailure, match=r"failed 2/2 starts of multi/left_at_krucza.*timeout"):
        demonstrate("multi/left_at_krucza", 2, 0, config=ExpertConfig(max_acceleration=0.0))
    with pytest.raises(UnknownBehaviorError, match="valid ids"):
        demonstrate("multi/nowhere", 2, 0)


def test_krucza_approach_states_overlap(demos):
    """The four multi behaviours that reach Krucza arrive there alike (why BC fails).

    At a line 150 px before the junction box, no classifier tells them apart better than
    chance; where they have started to turn (20 px before the box: the right turn's arc
    starts 70 px before it) the same classifiers do, so the check can fail.
    """
    trajs = {b: demos[b, 0] for b in KRUCZA}
    near = approach_overlap(trajs, "alley_east:W", 150.0)
    assert near["chance"] == 0.25 and near["n"] == [100] * 4
    assert near["accuracy_logistic"] < near["chance"] + 0.1
    assert near["accuracy_knn"] < near["chance"] + 0.1
    assert np.all(near["range_overlap"] > 0.8)
    past = approach_overlap(trajs, "alley_east:W", 20.0)
    assert max(past["accuracy_logistic"], past["accuracy_knn"]) > near["chance"] + 0.2
    assert past["range_overlap"].min() < 0.5


def test_save_and_load_round_trip(demos, tmp_path):
    trajs = demos[IDS[3], 0][:7]
    path = save_demonstrations(tmp_path / "sub" / "d.npz", trajs, seed=0)
    back = load_demonstrations(path)
    assert len(back) == 7
    for a, b in zip(trajs, back):
        assert np.array_equal(a.states, b.states) and np.array_equal(a.actions, b.actions)
        assert a.behavior == b.behavior and a.success == b.success
    assert [p.name for p in path.parent.iterdir()] == ["d.npz"]  # no temp file left behind


def test_lcil_world_command(tmp_path):
    out = tmp_path / "world"
    res = CliRunner().invoke(app, ["world", "--out", str(out), "--n", "2", "--seed", "3"])
    assert res.exit_code == 0, res.output
    for bid in IDS:
        f = out / f"{bid}.npz"
        assert f.is_file(), f
        trajs = load_demonstrations(f)
        assert len(trajs) == 2 and all(t.behavior == bid for t in trajs)
        assert bid in res.output
    again = demonstrate(IDS[5], 2, 3)
    assert np.array_equal(load_demonstrations(out / f"{IDS[5]}.npz")[1].states, again[1].states)
    png = out / "map.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 50_000
    bad = CliRunner().invoke(app, ["world", "--out", str(out), "--n", "0"])
    assert bad.exit_code != 0
