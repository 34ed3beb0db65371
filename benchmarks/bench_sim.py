"""Simulator throughput, measured side by side with HighwayEnv in one process.

Run: `.venv/bin/python benchmarks/bench_sim.py [--quick]` (highway-env comes with the
`bench` extra: `pip install -e ".[bench]"`). Prints a table and writes
`benchmarks/results/bench_sim.json`.

What it measures (best of `--repeats` timings each, since the CPU may be shared):

* (a) batched dynamics: `lcil.sim.dynamics.step` on N cars (car-steps/s), and the full
  batched rollout step (dynamics + `RoadMap.on_road` + windowed route progress, as in
  `lcil.sim.rollout`) on N cars replaying the states of an expert rollout, so positions
  are realistic;
* (b) single env: `gymnasium.make("lcil/Warsaw-v0")` steps/s, replaying expert actions
  recorded beforehand (resets included, expert excluded), and HighwayEnv `roundabout-v0`
  steps/s with random actions, quoted as a ratio;
* (c) the thesis's whole demonstration set: 9 behaviours × 100 trajectories with
  `lcil.world.expert.demonstrate`.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results" / "bench_sim.json"

TARGETS = {
    "dynamics_car_steps_per_s": 1e6,
    "warsaw_steps_per_s": 1e4,
    "warsaw_over_highway": 200.0,
    "demonstrations_s": 5.0,
}


def best_time(fn, repeats: int) -> float:
    """Smallest wall time (s) of `repeats` calls of fn()."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench_dynamics(n_cars: int, n_steps: int, repeats: int) -> dict:
    from lcil.sim.dynamics import step

    rng = np.random.default_rng(0)
    states0 = np.zeros((n_cars, 4), np.float32)
    states0[:, :2] = rng.uniform(0, 1000, (n_cars, 2))
    states0[:, 2] = rng.uniform(-np.pi, np.pi, n_cars)
    actions = rng.uniform(-1, 1, (n_steps, n_cars, 2)).astype(np.float32)

    def run():
        s = states0
        for t in range(n_steps):
            s = step(s, actions[t])

    dt = best_time(run, repeats)
    return {"n_cars": n_cars, "n_steps": n_steps, "seconds": dt, "car_steps_per_s": n_cars * n_steps / dt}


def bench_rollout_step(n_cars: int, repeats: int) -> dict:
    """dynamics + on_road + progress per step, on the states of an expert rollout of n cars."""
    from lcil.sim.dynamics import step
    from lcil.sim.mapfile import load_map
    from lcil.sim.rollout import rollout
    from lcil.world.behaviors import get_behavior
    from lcil.world.expert import Expert
    from lcil.world.starts import sample_starts

    roadmap = load_map()
    b = get_behavior("multi/left_at_krucza")
    path = b.path(roadmap)
    starts = sample_starts(b, n_cars, np.random.default_rng(0))
    ro = rollout(Expert(b, roadmap).act, starts, path)
    T = min(len(s) for s in ro.states)  # steps every car ran; all cars active throughout
    S = np.stack([s[:T] for s in ro.states], axis=1)  # (T, N, 4)
    A = np.stack([a[:T] for a in ro.actions], axis=1)  # (T, N, 2)

    S = S.astype(np.float64)  # rollout simulates in float64
    s_prev0 = path.project(S[0, :, :2])[0]

    def run():
        s_prev = s_prev0
        for t in range(T):
            s = step(S[t], A[t].astype(np.float64))
            xy = s[:, :2]
            roadmap.on_road(xy)
            # Windowed progress around each car's last arc length, as lcil.sim.rollout does.
            s_prev = path.project(xy, near_s=s_prev)[0]
            np.clip(s_prev / path.length, 0.0, 1.0)

    dt = best_time(run, repeats)
    return {"n_cars": n_cars, "n_steps": T, "seconds": dt, "car_steps_per_s": n_cars * T / dt}


def bench_warsaw_env(min_steps: int, repeats: int) -> dict:
    import gymnasium

    import lcil  # noqa: F401  (registers lcil/Warsaw-v0)
    from lcil.world.behaviors import BEHAVIORS
    from lcil.world.expert import Expert

    env = gymnasium.make("lcil/Warsaw-v0")
    experts = {bid: Expert(b, env.unwrapped.roadmap) for bid, b in BEHAVIORS.items()}
    # Record expert action sequences of whole episodes (not timed).
    episodes: list[tuple[int, str, np.ndarray]] = []
    total, seed = 0, 0
    ids = list(BEHAVIORS)
    while total < min_steps:
        bid = ids[seed % len(ids)]
        env.reset(seed=seed, options={"behavior": bid})
        acts, done = [], False
        while not done:
            a = experts[bid].act(env.unwrapped.car_state[None])[0]
            acts.append(a)
            _, _, term, trunc, _ = env.step(a)
            done = term or trunc
        episodes.append((seed, bid, np.asarray(acts, np.float32)))
        total += len(acts)
        seed += 1

    def run():
        for seed, bid, acts in episodes:
            env.reset(seed=seed, options={"behavior": bid})
            for a in acts:
                env.step(a)

    dt = best_time(run, repeats)
    env.close()
    return {"episodes": len(episodes), "steps": total, "seconds": dt, "steps_per_s": total / dt}


def bench_highway(n_steps: int, repeats: int) -> dict:
    import gymnasium

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import highway_env  # noqa: F401

        env = gymnasium.make("roundabout-v0")
        env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.integers(env.action_space.n, size=n_steps)

    def run():
        env.reset(seed=0)
        for a in actions:
            _, _, term, trunc, _ = env.step(int(a))
            if term or trunc:
                env.reset()

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        dt = best_time(run, repeats)
    env.close()
    import highway_env as hw

    return {"version": getattr(hw, "__version__", "?"), "steps": n_steps, "seconds": dt, "steps_per_s": n_steps / dt}


def bench_demonstrations(n: int, repeats: int) -> dict:
    from lcil.world.behaviors import BEHAVIORS
    from lcil.world.expert import demonstrate

    demonstrate(next(iter(BEHAVIORS)), 2, 0)  # warm caches (map, reference paths)
    counts = {}

    def run():
        for bid in BEHAVIORS:
            trajs = demonstrate(bid, n, 0)
            counts[bid] = sum(len(t.states) for t in trajs)

    dt = best_time(run, repeats)
    return {
        "behaviors": len(BEHAVIORS),
        "per_behavior": n,
        "seconds": dt,
        "samples": int(sum(counts.values())),
    }


def write_json(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(data, f, indent=2)
        f.write("\n")
    os.replace(tmp, path)


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="fewer steps (smoke test, numbers are noisy)")
    p.add_argument("--repeats", type=int, default=3, help="timings per measurement; the best is kept")
    p.add_argument("--out", type=Path, default=None, help=f"default {RESULTS} (…_quick.json with --quick)")
    args = p.parse_args(argv)
    if args.out is None:
        args.out = RESULTS.with_name("bench_sim_quick.json") if args.quick else RESULTS
    q = args.quick
    r = 1 if q else args.repeats

    res: dict = {}
    res["dynamics_1024"] = bench_dynamics(1024, 100 if q else 1000, r)
    res["dynamics_4096"] = bench_dynamics(4096, 50 if q else 500, r)
    res["rollout_step_1024"] = bench_rollout_step(1024, r)
    res["warsaw_env"] = bench_warsaw_env(1000 if q else 20_000, r)
    res["highway_roundabout"] = bench_highway(20 if q else 200, r)
    res["demonstrations"] = bench_demonstrations(10 if q else 100, 1 if q else min(r, 2))

    ratio = res["warsaw_env"]["steps_per_s"] / res["highway_roundabout"]["steps_per_s"]
    summary = {
        "dynamics_car_steps_per_s": res["dynamics_1024"]["car_steps_per_s"],
        "rollout_step_car_steps_per_s": res["rollout_step_1024"]["car_steps_per_s"],
        "warsaw_steps_per_s": res["warsaw_env"]["steps_per_s"],
        "highway_steps_per_s": res["highway_roundabout"]["steps_per_s"],
        "warsaw_over_highway": ratio,
        "demonstrations_s": res["demonstrations"]["seconds"],
    }
    met = {k: (summary[k] <= v if k == "demonstrations_s" else summary[k] >= v) for k, v in TARGETS.items()}
    out = {
        "benchmark": "bench_sim",
        "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "quick": q,
        "repeats": r,
        "machine": {"python": sys.version.split()[0], "platform": platform.platform(), "cpus": os.cpu_count()},
        "summary": summary,
        "targets": TARGETS,
        "met": met,
        "details": res,
    }

    rows = [
        ("dynamics, 1024 cars", f"{summary['dynamics_car_steps_per_s']:,.0f} car-steps/s", "≥ 1,000,000"),
        ("dynamics, 4096 cars", f"{res['dynamics_4096']['car_steps_per_s']:,.0f} car-steps/s", ""),
        (
            "rollout step (dyn+on_road+progress), 1024",
            f"{summary['rollout_step_car_steps_per_s']:,.0f} car-steps/s",
            "",
        ),
        ("lcil/Warsaw-v0 single env", f"{summary['warsaw_steps_per_s']:,.0f} steps/s", "≥ 10,000"),
        ("highway-env roundabout-v0", f"{summary['highway_steps_per_s']:,.1f} steps/s", ""),
        ("Warsaw / roundabout", f"{ratio:,.0f}×", "≥ 200×"),
        (
            f"demonstrations {res['demonstrations']['behaviors']}×{res['demonstrations']['per_behavior']}",
            f"{summary['demonstrations_s']:.2f} s ({res['demonstrations']['samples']:,} samples)",
            "≤ 5 s",
        ),
    ]
    w = max(len(a) for a, _, _ in rows)
    print(f"{'measurement':<{w}}  {'result':<32}  target")
    for a, b, c in rows:
        print(f"{a:<{w}}  {b:<32}  {c}")
    print("targets met:", ", ".join(f"{k}={'yes' if v else 'NO'}" for k, v in met.items()))
    write_json(args.out, out)
    print(f"wrote {args.out}")
    return out


if __name__ == "__main__":
    main()
