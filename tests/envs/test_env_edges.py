"""The env's edges: starts on its own map, custom behaviours, the end of an episode,
non-real and out-of-range actions, `info` typed alike at every step, the async vector
env's instructions, and `check_env` on an install without pygame."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium
import numpy as np
import pytest

import lcil
from lcil.envs import make_vec
from lcil.envs.warsaw import RUNNING_OUTCOME, EpisodeEndedError, InvalidActionError, WarsawEnv
from lcil.sim.mapfile import load_map, shipped_path
from lcil.world.behaviors import BEHAVIORS, UnknownBehaviorError, load_behaviors
from lcil.world.expert import Expert

SRC = Path(lcil.__file__).resolve().parents[1]


def test_starts_are_drawn_on_the_envs_own_map(tmp_path):
    # The shipped map with the Alley 300 px longer to the east: routes on alley_east:W
    # start 300 px further east.
    text = shipped_path("warsaw.toml").read_text()
    assert text.count("to = [2350.0, 2000.0]") == 1
    (tmp_path / "longer.toml").write_text(text.replace("to = [2350.0, 2000.0]", "to = [2650.0, 2000.0]"))
    custom = load_map(tmp_path / "longer.toml")
    bid = "multi/left_at_krucza"
    assert BEHAVIORS[bid].route[0] == "alley_east:W"
    env = WarsawEnv(behavior=bid, roadmap=custom)
    for seed in range(5):
        obs, info = env.reset(seed=seed)
        x = float(env.car_state[0])
        assert 2650 - 150 - 1e-3 <= x <= 2650 + 1e-3, x  # within the start distribution's 150 px
        assert info["route_progress"] < 0.1 and info["on_road"]
        assert obs["state"][0] == env.car_state[0]


def test_custom_behaviours_from_load_behaviors():
    mine = load_behaviors()  # fresh objects, not lcil.BEHAVIORS's
    chosen = {k: mine[k] for k in ("multi/left_at_krucza", "composite/u_shape")}
    env = WarsawEnv(behaviors=chosen)
    seen = {env.reset(seed=s)[1]["behavior"] for s in range(12)}
    assert seen == set(chosen)
    _obs, info = env.reset(seed=0, options={"behavior": "composite/u_shape"})
    assert env.behavior is chosen["composite/u_shape"]
    _obs, info = env.reset(seed=0, options={"behavior": mine["multi/right_at_krucza"]})  # an object passes
    assert info["behavior"] == "multi/right_at_krucza"
    with pytest.raises(UnknownBehaviorError, match="composite/u_shape"):
        env.reset(seed=0, options={"behavior": "multi/right_at_krucza"})  # not among this env's ids
    with pytest.raises(TypeError, match="Behavior"):
        WarsawEnv(behaviors=["multi/left_at_krucza"])


def test_step_after_the_end_raises_until_reset():
    env = WarsawEnv(behavior="multi/straight_to_roundabout", max_steps=3)
    env.reset(seed=0)
    for _ in range(3):
        _, _, _term, trunc, _ = env.step(np.zeros(2, np.float32))
    assert trunc
    with pytest.raises(EpisodeEndedError, match="reset"):
        env.step(np.zeros(2, np.float32))
    env.reset(seed=0)
    env.step(np.zeros(2, np.float32))  # a new episode steps again


@pytest.mark.parametrize(
    "action",
    [
        np.array([0.5 + 1j, 0.0]),
        ["1", "0"],
        np.array(["0.5", "0"]),
        [0.5, None],
        np.array([True, False]),
        [[0.1, 0.2], [0.3]],
    ],
    ids=["complex", "str-list", "str-array", "none", "bool", "ragged"],
)
def test_non_real_actions_are_rejected(action):
    env = WarsawEnv()
    env.reset(seed=0)
    with pytest.raises(InvalidActionError, match=r"real numbers|2 numbers"):
        env.step(action)


def test_finite_out_of_range_actions_are_clipped():
    def run(actions):
        env = WarsawEnv(behavior="multi/left_at_krucza")
        env.reset(seed=1)
        for a in actions:
            env.step(a)
        return env.car_state

    big = [np.array([1e39, -1e300]), [3.0, -2.0], np.array([1e39, 1e39], np.float64)]
    clipped = [np.array([1.0, -1.0], np.float32), np.array([1.0, -1.0], np.float32), np.array([1.0, 1.0], np.float32)]
    np.testing.assert_array_equal(run(big), run(clipped))
    env = WarsawEnv()
    env.reset(seed=0)
    with pytest.raises(InvalidActionError, match="finite"):
        env.step([np.inf, 0.0])


def test_info_has_the_same_keys_and_types_at_every_step():
    bid = "multi/roundabout_first_exit"
    env = WarsawEnv(behavior=bid, traffic=2)
    expert = Expert(BEHAVIORS[bid], env.roadmap)
    _, info = env.reset(seed=2)
    infos = [info]
    while True:
        _, r, term, trunc, info = env.step(expert.act(env.car_state[None])[0])
        assert type(r) is float
        infos.append(info)
        if term or trunc:
            break
    want = {k: type(v) for k, v in infos[0].items()}
    assert want == {
        "behavior": str,
        "route_progress": float,
        "on_road": bool,
        "success": bool,
        "collision": bool,
        "outcome": str,
    }
    for i in infos:
        assert {k: type(v) for k, v in i.items()} == want
    assert [i["outcome"] for i in infos[:-1]] == [RUNNING_OUTCOME] * (len(infos) - 1)
    assert infos[-1]["outcome"] != RUNNING_OUTCOME


def test_async_and_sync_vector_envs_give_the_same_instructions():
    got = {}
    for mode in ("sync", "async"):
        env = make_vec(2, vectorization_mode=mode)
        obs, _ = env.reset(seed=3)
        texts = [tuple(obs["instruction"])]
        for _ in range(3):
            obs, *_ = env.step(np.zeros((2, 2), np.float32))
            texts.append(tuple(obs["instruction"]))
        env.close()
        got[mode] = texts
    assert got["async"] == got["sync"]
    assert all(t.strip() for t in got["sync"][0])  # real sentences, not blank padding
    # Gymnasium's own async default (shared memory) would return blank instructions: refused.
    with pytest.raises(ValueError, match="shared_memory=False"):
        gymnasium.make_vec("lcil/Warsaw-v0", 2, vectorization_mode="async")


def test_check_env_passes_without_pygame():
    """A base install (no pygame): "human" is not offered, and Gymnasium's checker is clean."""
    code = textwrap.dedent("""
        import sys, warnings
        sys.modules["pygame"] = None  # any import of pygame now fails, as on a base install
        warnings.simplefilter("error")
        import gymnasium, lcil, lcil.envs
        from gymnasium.utils.env_checker import check_env
        env = gymnasium.make("lcil/Warsaw-v0").unwrapped
        assert env.metadata["render_modes"] == ["rgb_array"], env.metadata
        check_env(env)
        try:
            lcil.envs.WarsawEnv(render_mode="human")
        except ImportError as e:
            assert "pip install pygame-ce" in str(e), e
        else:
            raise AssertionError("render_mode='human' accepted without pygame")
        print("clean")
    """)
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0 and r.stdout.strip() == "clean", r.stderr[-3000:]


def test_reset_can_place_the_car_at_a_given_start():
    env = WarsawEnv(behavior="multi/left_at_krucza")
    env.reset(seed=0)
    start = env.car_state + np.array([0.0, 3.0, 0.0, 1.0], np.float32)
    obs, _info = env.reset(seed=9, options={"start": start})
    np.testing.assert_array_equal(env.car_state, start)
    np.testing.assert_array_equal(obs["state"], start)
    for bad in ([1.0, 2.0, 3.0], [np.nan, 0, 0, 0], ["a", "b", "c", "d"]):
        with pytest.raises(ValueError, match="'start' must be 4 finite numbers"):
            env.reset(seed=0, options={"start": bad})
