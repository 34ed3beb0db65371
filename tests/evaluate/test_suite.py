"""The closed-loop suite's numbers, checked with hand-written policies of known behaviour."""

import numpy as np
import pytest

from lcil.evaluate.rates import confusion, rate, sensitivity
from lcil.evaluate.suite import RunRef, evaluate_run, group_node, start_groups
from lcil.report.closed_loop import summary_table
from lcil.world.expert import Expert

MULTI = [
    "multi/straight_to_roundabout",
    "multi/right_at_krucza",
    "multi/left_at_krucza",
    "multi/uturn_at_krucza",
    "multi/roundabout_first_exit",
    "multi/roundabout_second_exit",
]
N = 6


class Obedient:
    """Drives the expert of whatever behaviour it is told: follows every instruction."""

    conditioning = "behavior"

    def __init__(self):
        self.experts = {b: Expert(b) for b in MULTI}

    def act(self, states, told):
        out = np.zeros((len(states), 2), np.float32)
        told = np.asarray(told, dtype=object)
        for b, e in self.experts.items():
            if (told == b).any():
                out[told == b] = e.act(states[told == b])
        return out


class Deaf:
    """Ignores its instruction: always turns right at Krucza (and takes exit 1 at the roundabout)."""

    def __init__(self):
        self.right, self.exit1 = Expert("multi/right_at_krucza"), Expert("multi/roundabout_first_exit")

    def act(self, states, told=None):
        # The two start lanes are far apart: pick the expert by where the car is.
        near_roundabout = states[:, 0] < 1550
        out = self.right.act(states)
        if near_roundabout.any():
            out[near_roundabout] = self.exit1.act(states[near_roundabout])
        return out


def test_groups_and_their_decision_points():
    assert start_groups(MULTI) == [MULTI[:4], MULTI[4:]]
    assert group_node(MULTI[:4]) == "alley_krucza" and group_node(MULTI[4:]) == "roundabout"
    assert group_node(["composite/second_right", "ambiguous/second_left"]) == "swietokrzyska_marszalkowska"


@pytest.fixture(scope="module")
def evals():
    ref = RunRef("cil", "multi-confusion", None)
    return {
        "obedient": evaluate_run(ref, N, seed=0, behaviors=MULTI, policy=Obedient()),
        "deaf": evaluate_run(ref, N, seed=0, behaviors=MULTI, policy=Deaf()),
    }


def test_an_obedient_policy_follows_every_swapped_instruction(evals):
    ev = evals["obedient"]
    assert rate(ev, MULTI, "test").mean == 1.0
    for s in sensitivity(ev):
        assert s.rate("following").mean == 1.0 and s.rate("accuracy").mean == 1.0
        assert s.rate("follows_swapped").mean == 1.0 and s.rate("changed").mean == 1.0
        assert s.rate("follows_swapped").n == N * len(s.group)  # every test start driven again


def test_a_policy_deaf_to_language_scores_at_chance(evals):
    ev = evals["deaf"]
    for s in sensitivity(ev):
        assert s.rate("changed").k == 0  # the same start, another instruction: the same branch
        # It completes exactly one member's route from every start: 1/k of the swaps.
        assert s.rate("follows_swapped").k / s.rate("follows_swapped").n == pytest.approx(s.chance)
        assert s.rate("following").k / s.rate("following").n == pytest.approx(s.chance)
    node, _labels, counts = confusion(ev, MULTI[:4])
    assert node == "alley_krucza"
    assert all(set(c) == {"right"} for c in counts.values())  # every row executed "right"
    assert "| BC" not in summary_table([ev]) and "CIL" in summary_table([ev])


def test_dagger_runs_only_on_the_presets_experiments(tmp_path, monkeypatch):
    # The quick preset gives DAgger rounds to Multi only; composite runs are evaluated as they are.
    import types

    import lcil.experiments.closed_loop as ecl

    calls, evaluated = [], []
    monkeypatch.setattr(ecl, "dagger", lambda config, run_dir, **kw: calls.append(run_dir) or run_dir / "dagger_1")
    monkeypatch.setattr(ecl, "evaluate_run", lambda ref, *a, **kw: evaluated.append(ref))
    monkeypatch.setattr(ecl, "summary_json", lambda evals: {})
    monkeypatch.setattr(ecl, "closed_loop_section", lambda *a, **kw: ("", []))
    records = [
        types.SimpleNamespace(
            spec=types.SimpleNamespace(algo="cil", train_experiment=e, seeds=1), config=None, dir=tmp_path / e
        )
        for e in ("multi-confusion", "composite-ambiguous")
    ]
    preset = types.SimpleNamespace(
        dagger_rounds=1,
        dagger_experiments=("multi-confusion",),
        closed_loop_episodes=1,
        closed_loop_max_steps=None,
        paraphrase_episodes=0,
    )
    ecl.reproduce_section(tmp_path, preset, records)
    assert calls == [tmp_path / "multi-confusion"]
    assert [(r.experiment, r.dagger_round) for r in evaluated if r.algo == "cil"] == [
        ("multi-confusion", 0),
        ("composite-ambiguous", 0),
        ("multi-confusion", 1),
    ]


def test_the_sensitivity_table_tests_the_right_branch_against_chance(evals):
    from lcil.report.closed_loop import sensitivity_table

    def cells(ev):
        rows = [ln.split(" | ") for ln in sensitivity_table([ev]).splitlines() if "`" in ln or "all groups" in ln]
        return {r[2]: r[6] for r in rows}  # behaviours sharing a start → "k/n, binomial p"

    # deaf: the group of 4 at Krucza all turn right, so 1 of 4 instructions is right in every start: 6 of 24 =
    # 1/4 exactly, the two-sided exact p 1; the obedient policy: 24 of 24 against 1/4, p = 0.25^24 < 0.001
    deaf, obedient = cells(evals["deaf"]), cells(evals["obedient"])
    krucza = next(k for k in deaf if k.count("`") == 8)
    assert deaf[krucza] == "6/24, p = 1.000"
    assert obedient[krucza] == "24/24, p < 0.001"
