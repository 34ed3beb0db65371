"""FiLM-CIL: the sentence scales and shifts the action network's hidden features."""

from __future__ import annotations

import pytest
import torch

from lcil.models import FiLMCIL, ModelSpec
from lcil.models.layers import SeedFiLM, SeedMLP
from lcil.train.data import sentence_table, synthetic_dataset

pytestmark = pytest.mark.usefixtures("one_torch_thread")
S = 2


@pytest.fixture(scope="module")
def data():
    ds, words, vectors = synthetic_dataset(n_behaviors=2, trajectories=4, samples_per_trajectory=8)
    return ds, sentence_table(ds.tokens, words, vectors)


def _model(ds, table) -> FiLMCIL:
    spec = ModelSpec(
        algo="film", n_seeds=S, state_shift=ds.state_shift, state_scale=ds.state_scale, vocab_size=len(table.words)
    )
    return FiLMCIL(spec).initialize([0, 1], "default").eval()


def _two_sentences(ds):
    """A batch of one state, once with a sentence of behaviour 0 and once of behaviour 1."""
    split = ds.splits["train"]
    a = int(torch.nonzero(split.behavior == 0)[0])
    b = int(torch.nonzero(split.behavior == 1)[0])
    states = split.states[[a, a]].expand(S, 2, 4)
    ids = split.sentence[[a, b]].expand(S, 2)
    return states, ids


def test_the_film_layer_scale_and_shift_depend_on_the_condition():
    film = SeedFiLM(S, 4, 6)
    gen = torch.Generator().manual_seed(0)
    film.generator.init_seed(0, gen, "default")
    film.generator.init_seed(1, gen, "default")
    c = torch.randn(S, 2, 4, generator=gen)
    scale, shift = film.scale_shift(c)
    assert scale.shape == shift.shape == (S, 2, 6)
    assert not torch.allclose(scale[:, 0], scale[:, 1]) and not torch.allclose(shift[:, 0], shift[:, 1])
    h = torch.randn(S, 2, 6, generator=gen)
    assert torch.allclose(film(h, c), h * scale + shift)
    film.identity_()
    assert torch.equal(film(h, c), h)


def test_changing_the_sentence_changes_the_action(data):
    ds, table = data
    model = _model(ds, table)
    states, ids = _two_sentences(ds)
    code, _ = model.code(ids, table)
    assert not torch.allclose(code[:, 0], code[:, 1])
    actions = model.act(states, code)
    # Same state, two sentences: two different actions, for every seed.
    assert (actions[:, 0] - actions[:, 1]).abs().amax(-1).min() > 1e-4


def test_identity_film_is_a_plain_state_only_network(data):
    ds, table = data
    model = _model(ds, table)
    for film in model.film.films:
        film.identity_()
    states, ids = _two_sentences(ds)
    code, _ = model.code(ids, table)
    actions = model.act(states, code)
    assert torch.equal(actions[:, 0], actions[:, 1])  # the sentence no longer matters
    plain = SeedMLP(S, model.spec.input_dim, model.spec.hidden, 2, model.spec.action_dim, batch_norm=True).eval()
    with torch.no_grad():
        for i, (lin, norm) in enumerate(zip(model.film.linears, model.film.norms)):
            plain.hidden[3 * i].weight.copy_(lin.weight)
            plain.hidden[3 * i + 1].load_state_dict(norm.state_dict())
        plain.head.load_state_dict(model.film.head.state_dict())
    assert torch.allclose(plain(model.normalize(states)), actions, atol=1e-6)


def test_film_cil_learns_to_act_by_sentence(data):
    """One state, two behaviours' sentences, two target actions: only the sentence tells them apart."""
    ds, table = data
    model = _model(ds, table).train()
    states, ids = _two_sentences(ds)
    states, ids = states.repeat(1, 8, 1), ids.repeat(1, 8)  # batch norm wants a batch
    targets = torch.tensor([[0.5, -0.5], [-0.5, 0.5]]).repeat(8, 1).expand(S, 16, 2)
    opt = torch.optim.Adam(model.parameters(), lr=1e-2)
    for _ in range(150):
        loss, _ = model.batch_loss(
            states + torch.randn_like(states) * torch.tensor([5.0, 5.0, 0.0, 0.0]), targets, ids, table
        )
        opt.zero_grad()
        loss.sum().backward()
        opt.step()
    assert torch.all(loss < 0.01), loss
