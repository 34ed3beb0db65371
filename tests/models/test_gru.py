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


def test_feedback_decoder_gradients_match_plain_autograd():
    """FeedbackGRU's hand-written backward against the same loop run step by step by autograd."""
    from lcil.models.gru import FeedbackGRU

    torch.manual_seed(3)
    S, N, L, D, H, O = 2, 5, 6, 8, 32, 8
    gru = SeedGRU(S, D + H, H).double()
    for s in range(S):
        gru.init_seed(s, torch.Generator().manual_seed(s), "default")
    w_out = torch.randn(S, H, O, dtype=torch.float64, requires_grad=True)
    b_out = torch.randn(S, 1, O, dtype=torch.float64, requires_grad=True)
    r = torch.randn(S, N, H, dtype=torch.float64, requires_grad=True)
    target = torch.randn(S, N, L, D, dtype=torch.float64)
    teacher = torch.rand(S, L) < 0.5

    def feedback(t, out):
        if t == 0:
            return torch.zeros(S, N, D, dtype=torch.float64)
        return torch.where(teacher[:, t].view(-1, 1, 1), target[:, :, t - 1], out.detach())

    def run(fused):
        h0 = torch.tanh(r)
        gi_ctx = torch.baddbmm(gru.b_ih, r, gru.w_ih[:, D:])
        if fused:
            out = FeedbackGRU.apply(gi_ctx, h0, gru.w_ih[:, :D], gru.w_hh, gru.b_hh, w_out, b_out, feedback, L)
        else:
            h, o, outs = h0, None, []
            for t in range(L):
                h = gru.cell(torch.baddbmm(gi_ctx, feedback(t, o), gru.w_ih[:, :D]), h)
                o = torch.baddbmm(b_out, h, w_out)
                outs.append(o)
            out = torch.stack(outs, 1)
        loss = (out - target.transpose(1, 2)).square().sum() + out.sin().sum()
        params = [r, w_out, b_out, *gru.parameters()]
        return out.detach(), torch.autograd.grad(loss, params)

    out_a, grads_a = run(True)
    out_b, grads_b = run(False)
    assert torch.allclose(out_a, out_b, atol=1e-10)
    for ga, gb in zip(grads_a, grads_b):
        assert torch.allclose(ga, gb, atol=1e-10)
