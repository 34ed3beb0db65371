"""Fault injection: every run-folder file × every fault × a finished and a
half-finished run × loading it, resuming it and reproducing it. Every cell ends in a named
error (an lcil error type whose message names the damaged file) or in a correct, complete
result (the undamaged run's actions, metrics and weights), never in a silent wrong one.

"reproduce" is what `lcil reproduce` does with a run of its grid (`runner.check_run`, then
the trainer, with the grid's data cache): a run whose files fail their check is emptied and
trained again, so its cells must all end in the correct, complete result.

Cells: 9 files (the run's 7, its manifest and lcil's marker `lcil.json`) × 4 faults × 2 states
× 3 actions, less the half-finished run's `done` (it has none) = 204. The same for a legacy
folder (no manifest and no marker, as written before they existed), with the faults that break
a file's structure (a legacy file's content cannot be verified, so `flip` is left out): 7 files
× 3 faults × 2 × 3, less `done` = 117. And a folder that lost its manifest (deleted: its marker
still records one) with a run file's bytes flipped: 7 files × 2 × 3, less `done` = 39, each a
named error naming the lost manifest, or (reproduce) the run trained again. 360 cells in all.
"""

import numpy as np
import pytest
import torch

from faults import FAULTS, inject, smoke_config
from lcil import Policy
from lcil.experiments.runner import check_run
from lcil.train import (
    CheckpointError,
    NotARunDirError,
    RunConfigMismatchError,
    RunDir,
    load_checkpoint,
    read_metrics,
    train,
)
from lcil.train.data import Dataset

pytestmark = [pytest.mark.slow, pytest.mark.usefixtures("one_torch_thread")]  # ≈ 300 cells, a third retraining

#: The files of the smoke L-CIL run (ST-CIL's sentence embeddings are tracked too, but this
#: run has none).
RUN_FILES = tuple(n for n in RunDir.TRACKED if n != RunDir.SENTENCE_EMBEDDINGS)
FILES = (*RUN_FILES, RunDir.MANIFEST, RunDir.MARKER)
STATES = ("finished", "half-finished")
ACTIONS = ("load", "resume", "reproduce")
CELLS = [
    (name, fault, state, action)
    for name in FILES
    for fault in FAULTS
    for state in STATES
    for action in ACTIONS
    if not (state == "half-finished" and name == RunDir.DONE)
]
LEGACY_CELLS = [
    (name, fault, state, action)
    for name in RUN_FILES
    for fault in FAULTS
    if fault != "flip"
    for state in STATES
    for action in ACTIONS
    if not (state == "half-finished" and name == RunDir.DONE)
]
MANIFEST_LOST_CELLS = [
    (name, "flip", state, action)
    for name in RUN_FILES
    for state in STATES
    for action in ACTIONS
    if not (state == "half-finished" and name == RunDir.DONE)
]
#: NotARunDirError: a legacy folder whose checkpoint is unreadable no longer proves it is lcil's
#: (it has no marker and no manifest), so it is refused as a folder lcil did not write.
NAMED_ERRORS = (CheckpointError, RunConfigMismatchError, NotARunDirError)


def _strip(rows):
    return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]


def _inputs(run):
    ds = Dataset.load(run / RunDir.DATASET)
    test = ds.splits["test"]
    return test.states[:16].numpy(), [ds.sentences[i] for i in test.sentence[:16].tolist()]


def _probe(run, inputs):
    """What the report reads of a run: all seeds' actions on fixed test states (the
    undamaged run's), its metrics, and its dataset's test states."""
    states, sentences = inputs
    actions = Policy.load_all(run).act(states, sentences)
    return actions, read_metrics(run), RunDir(run).load_dataset().splits["test"].states.numpy()


def _weights(run):
    return load_checkpoint(run / RunDir.CHECKPOINT)["model"]


@pytest.fixture(scope="module")
def expected(pristine):
    """The correct results: each state's load probe, and the finished run's metrics and weights."""
    inputs = _inputs(pristine["finished"])
    probes = {state: _probe(run, inputs) for state, run in pristine.items()}
    return {
        "inputs": inputs,
        "probe": probes,
        "final_metrics": _strip(read_metrics(pristine["finished"])),
        "final_weights": _weights(pristine["finished"]),
    }


def test_the_matrix_has_every_cell(pristine):
    """The cells are read off the run folders the trainer writes, not off the matrix's own lists:
    a file the trainer starts writing, or one a state has that the matrix skips, fails here."""
    on_disk = {
        state: {p.name for p in run.iterdir() if p.is_file() and p.name != "lock"} for state, run in pristine.items()
    }
    assert set(FILES) == on_disk["finished"]  # every file of a finished run, the manifest and the marker among them
    assert on_disk["finished"] - on_disk["half-finished"] == {RunDir.DONE}
    for state, names in on_disk.items():
        for name in names:
            for fault in FAULTS:
                for action in ACTIONS:
                    assert (name, fault, state, action) in CELLS, (name, fault, state, action)
                    legacy = name not in (RunDir.MANIFEST, RunDir.MARKER) and fault != "flip"
                    assert ((name, fault, state, action) in LEGACY_CELLS) == legacy, (name, fault, state, action)
                    lost = name not in (RunDir.MANIFEST, RunDir.MARKER) and fault == "flip"
                    assert ((name, fault, state, action) in MANIFEST_LOST_CELLS) == lost, (name, fault, state, action)
    # 9 files × 4 faults × 3 actions finished, 8 × 4 × 3 half-finished; legacy: 7 × 3 × 3 and 6 × 3 × 3;
    # a lost manifest: 7 × 3 and 6 × 3
    assert (len(FAULTS), len(ACTIONS)) == (4, 3)
    assert len(CELLS) == 9 * 4 * 3 + 8 * 4 * 3 == 204 and len(LEGACY_CELLS) == 7 * 3 * 3 + 6 * 3 * 3 == 117
    assert len(MANIFEST_LOST_CELLS) == 7 * 3 + 6 * 3 == 39


@pytest.mark.parametrize("name,fault,state,action", CELLS, ids=["-".join(c) for c in CELLS])
def test_a_damaged_file_gives_a_named_error_or_the_correct_result(
    copy_run, expected, data_cache, name, fault, state, action
):
    _cell(copy_run(state), expected, data_cache, name, fault, state, action)


@pytest.mark.parametrize("name,fault,state,action", LEGACY_CELLS, ids=["-".join(c) for c in LEGACY_CELLS])
def test_a_damaged_legacy_file_gives_a_named_error_or_the_correct_result(
    copy_run, expected, data_cache, name, fault, state, action
):
    run = copy_run(state)
    (run / RunDir.MANIFEST).unlink()
    (run / RunDir.MARKER).unlink()
    _cell(run, expected, data_cache, name, fault, state, action, legacy=True)


@pytest.mark.parametrize("name,fault,state,action", MANIFEST_LOST_CELLS, ids=["-".join(c) for c in MANIFEST_LOST_CELLS])
def test_a_flipped_file_of_a_folder_that_lost_its_manifest_gives_a_named_error_or_the_correct_result(
    copy_run, expected, data_cache, name, fault, state, action
):
    run = copy_run(state)
    (run / RunDir.MANIFEST).unlink()  # the marker still records that the folder has one
    _cell(run, expected, data_cache, name, fault, state, action, named=RunDir.MANIFEST)


def _cell(run, expected, data_cache, name, fault, state, action, legacy=False, named=None):
    """`named`: the file the error must name (default: the damaged one)."""
    named = named or name
    inject(run / name, fault)
    was_done = (run / RunDir.DONE).exists()
    try:
        if action == "load":
            got = _probe(run, expected["inputs"])
        elif action == "resume":
            train(smoke_config(), run, progress=False)
        else:
            check_run(RunDir(run))
            train(smoke_config(), run, progress=False, cache_dir=data_cache)
    except NAMED_ERRORS as e:
        assert action != "reproduce" or legacy, (
            f"reproduce must retrain a run whose files fail their check, not stop: {e}"
        )
        assert named in str(e), f"the error does not name the file {named}: {e}"
        assert (run / RunDir.DONE).exists() == was_done  # a refused resume finishes nothing
        return
    # No error: then the result must be the correct, complete one.
    if action == "load":
        want = expected["probe"][state]
        np.testing.assert_array_equal(got[0], want[0])
        assert got[1] == want[1]
        np.testing.assert_array_equal(got[2], want[2])
    else:
        assert _strip(read_metrics(run)) == expected["final_metrics"]
        got = _weights(run)
        assert all(torch.equal(got[k], v) for k, v in expected["final_weights"].items())
        assert RunDir(run).is_done and RunDir(run).verify()
