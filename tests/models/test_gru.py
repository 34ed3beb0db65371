"""The seed-batched GRU against torch.nn.GRU: outputs, gradients, padding, seeds."""

import torch
from torch import nn

from lcil.models.gru import SeedGRU
from lcil.models.layers import INIT_SCHEMES


def _pair(n_seeds=3, d_in=8, hidden=32, seed=0):
    torch.manual_seed(seed)
    refs = [nn.GRU(d_in, hidden, batch_first=True).double() for _ in range(n_seeds)]
    ours = SeedGRU(n_seeds, d_in, hidden).double()
    for s, g in enumerate(refs):
        ours.load_torch_gru(s, g)
    return refs, ours


def test_outputs_and_gradients_match_nn_gru():
    refs, ours = _pair()
    g = torch.Generator().manual_seed(1)
    x = torch.randn(3, 5, 7, 8, generator=g, dtype=torch.float64, requires_grad=True)
    h0 = torch.randn(3, 5, 32, generator=g, dtype=torch.float64)
    out, h = ours(x, h0=h0, return_outputs=True)
    (out.square().sum() + h.sin().sum()).backward()
    for s, ref in enumerate(refs):
        xs = x.detach()[s].clone().requires_grad_(True)
        ro, rh = ref(xs, h0[s].unsqueeze(0))
        assert torch.allclose(out[s], ro, atol=1e-5)
        assert torch.allclose(h[s], rh[0], atol=1e-5)
        (ro.square().sum() + rh[0].sin().sum()).backward()
        assert torch.allclose(x.grad[s], xs.grad, atol=1e-5)
        assert torch.allclose(ours.w_ih.grad[s], ref.weight_ih_l0.grad.t(), atol=1e-5)
        assert torch.allclose(ours.w_hh.grad[s], ref.weight_hh_l0.grad.t(), atol=1e-5)
        assert torch.allclose(ours.b_ih.grad[s, 0], ref.bias_ih_l0.grad, atol=1e-5)
        assert torch.allclose(ours.b_hh.grad[s, 0], ref.bias_hh_l0.grad, atol=1e-5)


def test_float32_matches_within_1e5():
    torch.manual_seed(0)
    ref = nn.GRU(8, 32, batch_first=True)
    ours = SeedGRU(1, 8, 32)
    ours.load_torch_gru(0, ref)
    x = torch.randn(1, 16, 20, 8)
    _, h = ours(x)
    _, rh = ref(x[0])
    assert (h[0] - rh[0]).abs().max() < 1e-5


def test_variable_lengths_match_packed_and_padding_is_inert():
    refs, ours = _pair(n_seeds=2)
    g = torch.Generator().manual_seed(2)
    lengths = torch.tensor([7, 3, 1, 5])
    x = torch.randn(2, 4, 7, 8, generator=g, dtype=torch.float64)
    _, h = ours(x, lengths)
    # Garbage in the padding must not change the final state.
    pad = torch.arange(7).view(1, 1, 7, 1) >= lengths.view(1, 4, 1, 1)
    x_noisy = torch.where(pad, torch.randn(x.shape, generator=g, dtype=torch.float64) * 100, x)
    _, h_noisy = ours(x_noisy, lengths)
    assert torch.equal(h, h_noisy)
    # Extra padding columns change nothing either.
    _, h_long = ours(torch.cat([x, torch.zeros(2, 4, 4, 8, dtype=torch.float64)], 2), lengths)
    assert torch.allclose(h, h_long, atol=1e-12)
    for s, ref in enumerate(refs):
        packed = nn.utils.rnn.pack_padded_sequence(x[s], lengths, batch_first=True, enforce_sorted=False)
        _, rh = ref(packed)
        assert torch.allclose(h[s], rh[0], atol=1e-10)


def test_each_seed_initialises_from_its_own_generator():
    for scheme in INIT_SCHEMES:
        a, b = SeedGRU(3, 8, 32), SeedGRU(1, 8, 32)
        for s, seed in enumerate([4, 5, 6]):
            a.init_seed(s, torch.Generator().manual_seed(seed), scheme)
        b.init_seed(0, torch.Generator().manual_seed(5), scheme)
        for pa, pb in zip(a.parameters(), b.parameters()):
            assert torch.equal(pa[1], pb[0])
        if scheme == "default":
            assert not torch.equal(a.w_ih[0], a.w_ih[1])
            assert a.w_hh.abs().max() <= 32**-0.5
        else:
            assert abs(a.w_ih.mean().item() - 0.1) < 0.005 and torch.all(a.b_ih == 0)
