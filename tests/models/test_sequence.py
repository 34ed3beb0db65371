"""The compiled whole-sequence recurrences (lcil.models.sequence) against the stepwise ones and
against finite differences: same outputs, same gradients, same numbers twice."""

import platform

import pytest
import torch
from test_cell import _check_gradient, _decoder_inputs, _encoder_inputs, _live, needs_kernel

from lcil.models import cell
from lcil.models.gru import FeedbackRecurrence, GRURecurrence, SeedGRU, TeacherForcing
from lcil.models.sequence import DecoderSequence, EncoderSequence

pytestmark = needs_kernel


def _encoder_loss(fn, x, h0, params, lengths, prefix, with_outputs=True):
    outs, last = fn.apply(x, h0, *params, lengths, prefix)
    loss = last.square().sum()
    if with_outputs:
        loss = loss + _live(outs, lengths).sin().sum()
    return loss, last


@pytest.mark.parametrize("with_outputs", [True, False])
@pytest.mark.parametrize("use_lengths", [True, False])
def test_encoder_sequence_equals_the_stepwise_recurrence_in_float64(with_outputs, use_lengths):
    x, h0, params, lengths, prefix = _encoder_inputs(torch.float64, seed=1)
    if not use_lengths:
        lengths, prefix = None, [x.shape[2]] * x.shape[1]
    results = []
    for fn in (EncoderSequence, GRURecurrence):
        with cell.use_kernel(fn is EncoderSequence):
            if lengths is None:
                outs, last = fn.apply(x, h0, *params, None, prefix)
                loss = last.square().sum() + (outs.sin().sum() if with_outputs else 0)
            else:
                loss, last = _encoder_loss(fn, x, h0, params, lengths, prefix, with_outputs)
            results.append([last.detach(), *torch.autograd.grad(loss, [x, h0, *params])])
    for a, b in zip(*results):
        assert torch.allclose(a, b, atol=1e-10, rtol=1e-10)


def test_encoder_sequence_gradients_match_finite_differences_in_float64():
    x, h0, params, lengths, prefix = _encoder_inputs(torch.float64, seed=2)
    _check_gradient(lambda *a: _encoder_loss(EncoderSequence, a[0], a[1], a[2:], lengths, prefix)[0], [x, h0, *params])


@pytest.mark.parametrize("teaching", ["mixed", "never"])
def test_decoder_sequence_equals_the_stepwise_recurrence_in_float64(teaching):
    args, feedback, L, prefix = _decoder_inputs(torch.float64, seed=3)
    if teaching == "never":  # free-running: every input is the own previous output
        feedback = TeacherForcing(feedback.target, None)
    results = []
    for fn in (DecoderSequence, FeedbackRecurrence):
        with cell.use_kernel(fn is DecoderSequence):
            out = fn.apply(*args, feedback, L, prefix)
            results.append([out.detach(), *torch.autograd.grad((out.sin() * out).sum(), args)])
    for a, b in zip(*results):
        assert torch.allclose(a, b, atol=1e-10, rtol=1e-10)


def test_decoder_sequence_gradients_match_finite_differences_in_float64():
    args, feedback, L, prefix = _decoder_inputs(torch.float64, seed=4, always_teach=True)
    _check_gradient(lambda *a: DecoderSequence.apply(*a, feedback, L, prefix).sin().sum(), args)


def test_float32_agrees_with_stepwise_and_repeats_bit_for_bit():
    def run(compiled):
        x, h0, params, lengths, prefix = _encoder_inputs(torch.float32, seed=5)
        dargs, feedback, L, dprefix = _decoder_inputs(torch.float32, seed=6)
        with cell.use_kernel(compiled):
            enc, dec = (EncoderSequence, DecoderSequence) if compiled else (GRURecurrence, FeedbackRecurrence)
            loss, last = _encoder_loss(enc, x, h0, params, lengths, prefix)
            out = dec.apply(*dargs, feedback, L, dprefix)
            grads = torch.autograd.grad(loss + out.square().sum(), [x, h0, *params, *dargs])
        return [last.detach(), out.detach(), *grads]

    a, again, stepwise = run(True), run(True), run(False)
    for x, y, z in zip(a, again, stepwise):
        assert torch.equal(x, y)
        assert torch.allclose(x, z, atol=1e-5, rtol=1e-5)


def test_seed_gru_runs_the_compiled_recurrence_on_cpu_and_the_stepwise_one_without_the_kernel():
    gru = SeedGRU(2, 3, 4)
    for s in range(2):  # made with torch.empty: uninitialised weights may be anything, NaN included
        gru.init_seed(s, torch.Generator().manual_seed(s), "default")
    x = torch.randn(2, 5, 6, 3, requires_grad=True)
    _, h = gru(x, torch.tensor([6, 4, 3, 2, 1]))
    assert type(h.grad_fn).__name__ == "EncoderSequenceBackward"
    with cell.use_kernel(False):
        _, h2 = gru(x, torch.tensor([6, 4, 3, 2, 1]))
    assert type(h2.grad_fn).__name__ == "GRURecurrenceBackward"
    assert torch.allclose(h, h2, atol=1e-5)


def test_compiled_recurrences_pass_torch_gradcheck_in_float64():
    """Every output's Jacobian against finite differences (the compiled Functions keep what
    they saved until the graph goes, so gradcheck's repeated backward is allowed here)."""
    x, h0, params, lengths, prefix = _encoder_inputs(torch.float64, seed=7)

    def encoder(x, h0, *params):
        outs, last = EncoderSequence.apply(x, h0, *params, lengths, prefix)
        return _live(outs, lengths), last

    assert torch.autograd.gradcheck(encoder, (x, h0, *params))
    args, feedback, L, dprefix = _decoder_inputs(torch.float64, seed=8, always_teach=True)
    assert torch.autograd.gradcheck(lambda *a: DecoderSequence.apply(*a, feedback, L, dprefix), tuple(args))


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device here")
def test_cuda_runs_the_stepwise_recurrences_and_agrees_with_the_compiled_cpu_ones():
    gru = SeedGRU(2, 3, 4)
    x = torch.randn(2, 5, 6, 3)
    lengths = torch.tensor([6, 4, 3, 2, 1])
    _, h_cpu = gru(x, lengths)
    _, h_gpu = gru.cuda()(x.cuda(), lengths.cuda())
    assert type(h_gpu.grad_fn).__name__ == "GRURecurrenceBackward"
    assert torch.allclose(h_cpu, h_gpu.cpu(), atol=1e-5)


#: A target every CPU of the architecture runs, against which the native build is compared.
GENERIC_TARGET = {"x86_64": "x86-64", "AMD64": "x86-64", "aarch64": "armv8-a", "arm64": "armv8-a"}


@pytest.mark.slow  # compiles the kernels twice
def test_a_generic_build_gives_the_native_builds_numbers_bit_for_bit(tmp_path, monkeypatch):
    """No fast-math, no contraction: the instruction set compiled for changes no bit (float32,
    whole recurrences and the stepwise loops' step kernels, forward and backward)."""
    generic = GENERIC_TARGET.get(platform.machine())
    if generic is None:
        pytest.skip(f"no generic target known for {platform.machine()}")
    monkeypatch.setenv("LCIL_KERNEL_DIR", str(tmp_path))
    builds = {target: cell.build(target) for target in ("native", generic)}
    assert all(builds.values()), "both builds compile"

    def run():
        x, h0, params, lengths, prefix = _encoder_inputs(torch.float32, seed=7)
        dargs, feedback, L, dprefix = _decoder_inputs(torch.float32, seed=8)
        loss, last = _encoder_loss(EncoderSequence, x, h0, params, lengths, prefix)
        out = DecoderSequence.apply(*dargs, feedback, L, dprefix)
        step_loss, step_last = _encoder_loss(GRURecurrence, x, h0, params, lengths, prefix)
        total = loss + out.square().sum() + step_loss
        return [last.detach(), out.detach(), step_last.detach(), *torch.autograd.grad(total, [x, h0, *params, *dargs])]

    results = []
    for lib in builds.values():
        with cell.use_library(lib):
            results.append(run())
    for a, b in zip(*results):
        assert torch.equal(a, b)
