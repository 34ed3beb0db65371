"""The fused GRU-step kernel (lcil.models.cell) against the torch-ops path and against autograd."""

import shutil

import pytest
import torch

from lcil.models import cell
from lcil.models.gru import FeedbackRecurrence, GRURecurrence, SeedGRU, TeacherForcing, _gates, active_prefix

needs_kernel = pytest.mark.skipif(
    shutil.which("cc") is None and shutil.which("gcc") is None, reason="no C compiler: the kernel cannot be built"
)


@needs_kernel
def test_kernel_builds_and_is_used_on_cpu_floats():
    assert cell.enabled()
    S, n, H = 2, 3, 4
    gx, gh = torch.randn(S, n, 3 * H), torch.randn(S, n, 3 * H)
    h, b_hn = torch.randn(S, n, H), torch.randn(S, 1, H)
    assert isinstance(_gates(gx, gh, h, b_hn, torch.empty(S, n, H)), torch.Tensor)  # the kernel's [r|z|n|q]
    with cell.use_kernel(False):
        assert isinstance(_gates(gx, gh, h, b_hn, torch.empty(S, n, H)), tuple)  # torch ops
    assert not cell.usable(gx.to(torch.float16))
    assert not cell.usable(gx.transpose(1, 2))  # a strided last dimension


def _check_gradient(f, inputs, directions=3, eps=1e-6):
    """Finite differences along random directions against the hand-written backward (float64).

    (`torch.autograd.gradcheck` runs a backward twice on one graph; these Functions free
    what they saved after the first.)"""
    grads = torch.autograd.grad(f(*inputs), inputs)
    g = torch.Generator().manual_seed(9)
    for _ in range(directions):
        v = [torch.randn(x.shape, generator=g, dtype=x.dtype) for x in inputs]
        with torch.no_grad():
            plus = f(*[x + eps * d for x, d in zip(inputs, v)])
            minus = f(*[x - eps * d for x, d in zip(inputs, v)])
        numeric = (plus - minus) / (2 * eps)
        analytic = sum((gr * d).sum() for gr, d in zip(grads, v))
        assert abs(float(numeric - analytic)) <= 1e-6 * max(1.0, abs(float(analytic)))


def _live(outs, lengths):
    """Only the states a row really has (entries past its length are not its state)."""
    L = outs.shape[1]
    live = torch.arange(L).view(1, L, 1, 1) < lengths.view(lengths.shape[0], 1, -1, 1)
    return torch.where(live, outs, torch.zeros((), dtype=outs.dtype))


def _encoder_inputs(dtype, seed=0):
    g = torch.Generator().manual_seed(seed)
    S, N, L, D, H = 2, 5, 6, 3, 4
    gru = SeedGRU(S, D, H).to(dtype)
    for s in range(S):
        gru.init_seed(s, torch.Generator().manual_seed(s), "default")
    lengths = torch.tensor([[6, 4, 4, 2, 1], [5, 6, 1, 3, 2]])
    x = torch.randn(S, L, N, D, generator=g, dtype=dtype, requires_grad=True)
    h0 = torch.randn(S, N, H, generator=g, dtype=dtype, requires_grad=True)
    params = [p.detach().clone().requires_grad_(True) for p in (gru.w_ih, gru.w_hh, gru.b_ih, gru.b_hh)]
    return x, h0, params, lengths, active_prefix(lengths, L, N)


def _decoder_inputs(dtype, seed=0, always_teach=False):
    g = torch.Generator().manual_seed(seed)
    S, N, L, D, H = 2, 4, 5, 3, 4

    def rand(*shape):
        return (0.5 * torch.randn(*shape, generator=g, dtype=dtype)).requires_grad_(True)

    args = [
        rand(S, N, 3 * H),
        rand(S, N, H),
        rand(S, D, 3 * H),
        rand(S, H, 3 * H),
        rand(S, 1, 3 * H),
        rand(S, H, D),
        rand(S, 1, D),
    ]
    target = torch.randn(S, L, N, D, generator=g, dtype=dtype)
    teach = torch.ones(S, L, dtype=dtype) if always_teach else (torch.rand(S, L, generator=g) < 0.5).to(dtype)
    return args, TeacherForcing(target, teach), L, active_prefix(torch.tensor([5, 5, 3, 1]), L, N)


@needs_kernel
@pytest.mark.parametrize("kernel", [True, False])
def test_encoder_recurrence_gradients_match_finite_differences_in_float64(kernel):
    x, h0, params, lengths, prefix = _encoder_inputs(torch.float64)

    def f(x, h0, *params):
        outs, last = GRURecurrence.apply(x, h0, *params, lengths, prefix)
        return _live(outs, lengths).sin().sum() + last.square().sum()

    with cell.use_kernel(kernel):
        _check_gradient(f, [x, h0, *params])


@needs_kernel
@pytest.mark.parametrize("kernel", [True, False])
def test_teacher_forced_decoder_gradients_match_finite_differences_in_float64(kernel):
    # Every input the true word: a fed-back output is a constant of the graph (detached), so
    # finite differences, which move it, would not measure the gradient the decoder defines.
    args, feedback, L, prefix = _decoder_inputs(torch.float64, always_teach=True)

    def f(*args):
        return FeedbackRecurrence.apply(*args, feedback, L, prefix).sin().sum()

    with cell.use_kernel(kernel):
        _check_gradient(f, args)


@needs_kernel
def test_kernel_equals_torch_ops_in_float32_and_repeats_bit_for_bit():
    def run(kernel):
        x, h0, params, lengths, prefix = _encoder_inputs(torch.float32, seed=4)
        dargs, feedback, L, dprefix = _decoder_inputs(torch.float32, seed=5)
        with cell.use_kernel(kernel):
            outs, last = GRURecurrence.apply(x, h0, *params, lengths, prefix)
            outs = _live(outs, lengths)
            dec = FeedbackRecurrence.apply(*dargs, feedback, L, dprefix)
            loss = outs.sin().sum() + last.square().sum() + dec.square().sum()
            grads = torch.autograd.grad(loss, [x, h0, *params, *dargs])
        return [outs.detach(), last.detach(), dec.detach(), *grads]

    fused, again, plain = run(True), run(True), run(False)
    for a, b, c in zip(fused, again, plain):
        assert torch.equal(a, b)  # same inputs → same numbers
        assert torch.allclose(a, c, atol=1e-5, rtol=1e-5)
