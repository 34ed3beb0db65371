"""Whole GRU recurrences in one compiled call each way (CPU): the default where it applies.

`lcil.models.gru`'s recurrences run a Python loop over steps, each step a handful of
small torch operations (products of `(n × 32) · (32 × 96)` per seed, gates): at these
sizes the time goes to dispatch and to passes over memory, not arithmetic.
`kernels/gru_sequence.c` runs the same equations over all steps of all seeds in one call,
row by row (each row's products and gates while its numbers are in registers and cache),
forward and backward, accumulating the weight gradients as it goes. The functions here
are drop-in replacements with the same inputs, outputs and gradients:

- `EncoderSequence` for `GRURecurrence` (any lengths, outputs and last states);
- `DecoderSequence` for `FeedbackRecurrence` with a `TeacherForcing` feedback (the "mse"
  sentence loss: the fed-back output is the read-out itself, a constant of the graph).

`sequence_usable` says where they apply: CPU float32/float64 with the kernel built
(`lcil.models.cell`); elsewhere (CUDA, "ce" decoding, `use_kernel(False)`) the stepwise
recurrences run. The two agree to float rounding (products are summed in another order),
and each is deterministic: same inputs, same numbers.
"""

from __future__ import annotations

from typing import Any, Protocol

import torch

from lcil.models import cell


def sequence_usable(*ts: torch.Tensor) -> bool:
    """Whether the compiled recurrences can take these tensors: CPU, one float dtype, kernel on."""
    t = ts[0]
    return (
        t.device.type == "cpu"
        and t.dtype in (torch.float32, torch.float64)
        and all(x.dtype == t.dtype and x.device == t.device for x in ts)
        and cell.enabled()
    )


def rz_folded(b_hh: torch.Tensor) -> torch.Tensor:
    """`[b_hr, b_hz, 0]`: the r and z gates add both biases, so the input's share carries them."""
    H = b_hh.shape[-1] // 3
    return torch.cat([b_hh[..., : 2 * H], torch.zeros_like(b_hh[..., 2 * H :])], -1)


def _prefix(prefix: list[int]) -> torch.Tensor:
    return torch.tensor(prefix, dtype=torch.int64)


def _p(t: torch.Tensor | None) -> int | None:
    return None if t is None else t.data_ptr()


def _check(rc: int, name: str) -> None:
    if rc:
        raise ValueError(f"{name}: hidden size too large for the compiled kernel")


class TaughtWords(Protocol):
    """What the compiled decoder reads of its feedback, a `lcil.models.gru.TeacherForcing` (named
    by its shape: this module sits below `lcil.models.gru`)."""

    target: torch.Tensor
    """(S, ≥L, N, D) the words, time-major."""
    teach: torch.Tensor | None
    """(S, ≥L) 0/1 per seed and step (None: never)."""


class EncoderSequence(torch.autograd.Function):
    """`lcil.models.gru.GRURecurrence`: `(x (S, L, N, D) time-major, h0, w_ih, w_hh, b_ih, b_hh,
    lengths, prefix)` → `(states after each step (S, L, N, H), last states (S, N, H))`."""

    # `ctx: Any` as in torch's own signatures: `FunctionCtx` declares neither `saved_tensors`,
    # `needs_input_grad` nor the attributes set here.
    @staticmethod
    def forward(
        ctx: Any,
        x: torch.Tensor,
        h0: torch.Tensor,
        w_ih: torch.Tensor,
        w_hh: torch.Tensor,
        b_ih: torch.Tensor,
        b_hh: torch.Tensor,
        lengths: torch.Tensor | None,
        prefix: list[int],
    ) -> tuple[torch.Tensor, torch.Tensor]:
        S, L, N, D = x.shape
        H = h0.shape[-1]
        x, w_ih, w_hh = x.contiguous(), w_ih.contiguous(), w_hh.contiguous()
        bx = (b_ih + rz_folded(b_hh)).contiguous()
        b_hn = b_hh[..., 2 * H :].contiguous()
        Hs = x.new_zeros(S, L + 1, N, H)
        Hs[:, 0] = h0
        saved = x.new_empty(S, L, N, 4 * H)
        pre = _prefix(prefix)
        _check(
            cell.function("gru_encoder_forward", x.dtype)(
                S, L, N, D, H, _p(x), _p(w_ih), _p(w_hh), _p(bx), _p(b_hn), _p(pre), _p(Hs), _p(saved)
            ),
            "encoder",
        )
        if lengths is None:
            h_last = Hs[:, L].clone()
        else:
            lengths = lengths.contiguous()
            h_last = Hs.gather(1, lengths.view(S, 1, N, 1).expand(S, 1, N, H)).squeeze(1)
        ctx.pre = pre
        ctx.save_for_backward(x, w_ih, w_hh, Hs, saved, lengths)
        return Hs[:, 1:], h_last

    @staticmethod
    def backward(ctx: Any, d_outs: torch.Tensor | None, d_last: torch.Tensor | None) -> tuple[torch.Tensor | None, ...]:
        x, w_ih, w_hh, Hs, saved, lengths = ctx.saved_tensors
        S, L, N, D = x.shape
        H = Hs.shape[-1]
        d_outs = None if d_outs is None else d_outs.contiguous()
        d_last = None if d_last is None else d_last.contiguous()
        dh = x.new_zeros(S, N, H)
        d_w_ih, d_w_hh = torch.zeros_like(w_ih), torch.zeros_like(w_hh)
        d_bx, d_bh = x.new_zeros(S, 1, 3 * H), x.new_zeros(S, 1, 3 * H)
        dx = torch.zeros_like(x) if ctx.needs_input_grad[0] else None
        _check(
            cell.function("gru_encoder_backward", x.dtype)(
                S,
                L,
                N,
                D,
                H,
                _p(x),
                _p(w_ih),
                _p(w_hh),
                _p(Hs),
                _p(saved),
                _p(ctx.pre),
                _p(d_outs),
                _p(d_last),
                _p(lengths if d_last is not None else None),
                _p(dh),
                _p(d_w_ih),
                _p(d_w_hh),
                _p(d_bx),
                _p(d_bh),
                _p(dx),
            ),
            "encoder",
        )
        return dx, dh, d_w_ih, d_w_hh, d_bx, d_bh, None, None


class DecoderSequence(torch.autograd.Function):
    """`lcil.models.gru.FeedbackRecurrence` with a `TeacherForcing` feedback (read-out size =
    word size): `(gi_fixed, h0, w_x, w_hh, b_hh, w_out, b_out, feedback, L, prefix)` → `(S, L, N, O)`."""

    @staticmethod
    def forward(
        ctx: Any,
        gi_fixed: torch.Tensor,
        h0: torch.Tensor,
        w_x: torch.Tensor,
        w_hh: torch.Tensor,
        b_hh: torch.Tensor,
        w_out: torch.Tensor,
        b_out: torch.Tensor,
        feedback: TaughtWords,
        L: int,
        prefix: list[int],
    ) -> torch.Tensor:
        S, N, H = h0.shape
        D, O = w_x.shape[1], w_out.shape[-1]
        if O != D:
            raise ValueError(
                "DecoderSequence feeds its output back as the next input: read-out size must be the word size"
            )
        gf = (gi_fixed + rz_folded(b_hh)).contiguous()
        w_x, w_hh, w_out = w_x.contiguous(), w_hh.contiguous(), w_out.contiguous()
        b_hn, b_o = b_hh[..., 2 * H :].contiguous(), b_out.contiguous()
        target = feedback.target[:, :L].contiguous()
        teach = None if feedback.teach is None else feedback.teach.to(h0.dtype).contiguous()
        Hs = h0.new_zeros(S, L + 1, N, H)
        Hs[:, 0] = h0
        saved = h0.new_empty(S, L, N, 4 * H)
        X, outs = h0.new_empty(S, L, N, D), h0.new_zeros(S, L, N, O)
        pre = _prefix(prefix)
        _check(
            cell.function("gru_decoder_forward", h0.dtype)(
                S,
                L,
                N,
                D,
                H,
                O,
                _p(gf),
                _p(w_x),
                _p(w_hh),
                _p(b_hn),
                _p(w_out),
                _p(b_o),
                _p(target),
                _p(teach),
                0 if teach is None else teach.stride(0),
                _p(pre),
                _p(Hs),
                _p(saved),
                _p(X),
                _p(outs),
            ),
            "decoder",
        )
        ctx.pre = pre
        ctx.save_for_backward(X, w_x, w_hh, w_out, Hs, saved)
        return outs

    @staticmethod
    def backward(ctx: Any, d_out: torch.Tensor) -> tuple[torch.Tensor | None, ...]:
        X, w_x, w_hh, w_out, Hs, saved = ctx.saved_tensors
        S, L, N, D = X.shape
        H, O = Hs.shape[-1], w_out.shape[-1]
        d_out = d_out.contiguous()
        dh, d_gf = X.new_zeros(S, N, H), X.new_zeros(S, N, 3 * H)
        d_w_x, d_w_hh, d_w_out = torch.zeros_like(w_x), torch.zeros_like(w_hh), torch.zeros_like(w_out)
        d_bh, d_b_out = X.new_zeros(S, 1, 3 * H), X.new_zeros(S, 1, O)
        _check(
            cell.function("gru_decoder_backward", X.dtype)(
                S,
                L,
                N,
                D,
                H,
                O,
                _p(X),
                _p(w_x),
                _p(w_hh),
                _p(w_out),
                _p(Hs),
                _p(saved),
                _p(ctx.pre),
                _p(d_out),
                _p(dh),
                _p(d_gf),
                _p(d_w_x),
                _p(d_w_hh),
                _p(d_bh),
                _p(d_w_out),
                _p(d_b_out),
            ),
            "decoder",
        )
        return d_gf, dh, d_w_x, d_w_hh, d_bh, d_w_out, d_b_out, None, None, None
