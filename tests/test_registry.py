"""Every registered algorithm, end to end: it trains a smoke run, loads as a Policy and drives.

Parametrised over `lcil.registry.ALGORITHMS`, so a new algorithm is covered the moment it
is registered (robomimic's per-variant test).
"""

from __future__ import annotations

import numpy as np
import pytest

from lcil import Policy
from lcil.evaluate import closed_loop
from lcil.evaluate.verifier import FAILURE_KINDS
from lcil.models import MODELS
from lcil.registry import ALGORITHMS, COLUMNS, CONDITIONINGS, EXPERIMENTS, FREEZE_RULES, get_algorithm, get_experiment
from lcil.train import make_config, read_metrics, train
from lcil.world.behaviors import collection_behaviors


def _experiment_of(algo: str) -> str:
    """The first experiment of Table 7.1 the thesis ran `algo` on (Multi for the others)."""
    return next((e.id for e in EXPERIMENTS.values() if algo in e.algorithms), "multi-confusion")


@pytest.fixture(scope="module")
def data_cache(tmp_path_factory):
    """One generated dataset per experiment for every algorithm's run."""
    return tmp_path_factory.mktemp("data_cache")


@pytest.mark.parametrize("algo", list(ALGORITHMS))
def test_algorithm_trains_loads_and_drives(algo, tmp_path, data_cache, one_torch_thread):
    record = get_algorithm(algo)
    if record.family == "stcil":
        pytest.importorskip("sentence_transformers", reason="ST-CIL needs the optional extra `encoder`")
    experiment = _experiment_of(algo)
    config = make_config("smoke", algo=algo, experiment=experiment, seeds=2, epochs=2)
    run_dir = train(config, tmp_path / algo, cache_dir=data_cache, progress=False)

    rows = read_metrics(run_dir)
    assert sorted({(r["epoch"], r["seed"]) for r in rows}) == [(1, 0), (1, 1), (2, 0), (2, 1)]
    assert all(np.isfinite(r["test_mse"]) for r in rows)
    assert ("train_sentence_loss" in rows[0]) == record.decodes
    assert ("frozen" in rows[0]) == (record.freeze is not None)

    policy = Policy.load(run_dir, seed=1)
    assert policy.algo == algo
    assert policy.model.conditioning == record.conditioning
    assert type(policy.model) is MODELS[record.family]

    behavior = collection_behaviors(get_experiment(experiment).train_collection)[0]
    result = closed_loop(policy, behavior, 2, seed=0, max_steps=40)
    assert result.seeds == [1]
    (outcomes,) = result.outcomes
    assert len(outcomes) == 2
    for o in outcomes:
        assert (o.failure is None) == o.success
        assert o.failure is None or o.failure in FAILURE_KINDS
        assert 1 <= o.steps <= 40


def test_registry_records_are_consistent():
    for a in ALGORITHMS.values():
        assert a.family in MODELS, a
        assert a.conditioning in CONDITIONINGS, a
        assert a.freeze in FREEZE_RULES, a
        assert MODELS[a.family].conditioning == a.conditioning, a
        assert a.cost > 0 and a.color.startswith("#"), a
    assert len({a.label for a in ALGORITHMS.values()}) == len(ALGORITHMS)
    assert len({a.color for a in ALGORITHMS.values()}) == len(ALGORITHMS)
    for e in EXPERIMENTS.values():
        assert set(e.algorithms) <= set(ALGORITHMS), e
    # Table 8.1: six columns; new-word columns only hold the sentence-reading algorithms.
    assert [c.label for c in COLUMNS] == ["Multi", "Multi LG", "Comp", "Comp LG", "Amb", "Amb LG"]
    lg = {c.label: c.algorithms() for c in COLUMNS}
    assert lg["Multi LG"] == ("elcil", "lcil")
    assert lg["Amb LG"] == ("elcil", "lcil", "elcil-f", "lcil-f")


def test_unknown_ids_name_the_valid_ones():
    with pytest.raises(KeyError, match="unknown algorithm 'dagger'; valid: bc, cil"):
        get_algorithm("dagger")
    with pytest.raises(KeyError, match="unknown experiment 'multi'; valid: multi-confusion"):
        get_experiment("multi")
