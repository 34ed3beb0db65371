"""A GRU written from matrix products, with weights batched over seeds.

PyTorch's fused `nn.GRU` cannot be batched over stacked weights (`torch.func.vmap` has no
batching rule for it), so the seeds of an algorithm could not train as one model. This
GRU computes exactly `nn.GRU`'s equations (gate order r, z, n as in PyTorch):

```
r  = σ(x W_ir + b_ir + h W_hr + b_hr)
z  = σ(x W_iz + b_iz + h W_hz + b_hz)
n  = tanh(x W_in + b_in + r ⊙ (h W_hn + b_hn))
h' = (1 − z) ⊙ n + z ⊙ h
```

with every weight carrying a leading seed dimension `S`: `w_ih (S, in, 3H)`,
`w_hh (S, H, 3H)`, biases `(S, 1, 3H)` (transposed with respect to `nn.GRU`'s
`(3H, in)`; `load_torch_gru` converts).

Variable lengths: sequences are right-padded. Every row runs to the longest sequence in
view and its final state is read at its own length, so padding never changes it; its
steps past the length compute values nobody reads, and no gradient enters them. Rows are
best ordered by length, longest first: a step then computes only the prefix of rows that
some seed still needs (`active_prefix`), so a short sentence costs its own length, not
the longest one's.

## Speed

On a small CPU this recurrence is bound by memory traffic and by the number of tensor
operations per step, not by arithmetic (a step's products are `(N × 32) · (32 × 96)`
per seed). Hence:

- One `torch.autograd.Function` per recurrence, with a hand-written backward: the forward
  loop runs without a graph (no autograd nodes per step), writes each state into one
  time-major buffer `(S, L+1, N, H)` and keeps each step's gates.
- Each step's input projection is its own small product (`x_t W_ih`) rather than one
  product over the whole sequence: its result is used while still in cache, where a
  whole-sequence projection would be written to memory and read back.
- The backward loop forms a step's four gate gradients in one `(S, n, 4H)` tensor laid
  out `[∂ghn, ∂pre_r, ∂pre_z, ∂pre_n]`: its first `3H` columns are what the recurrent
  product back-propagates (against `w_hh`'s columns taken in the order n, r, z), its last
  `3H` the gradient of the input projection, both without a copy. Weight and bias
  gradients are accumulated step by step (`baddbmm_` into a running sum) while that
  tensor is in cache; nothing is stacked, concatenated or kept for a bulk product.
- Biases ride along in products: the input carries a ones column, so `[x | 1] [W; b]`
  adds them (a broadcast bias makes `baddbmm` copy it element by element).
- A decoder state's recurrent product and its read-out share one product, forward
  (`h [W_hh | W_out]`) and backward.

`cell` is the plain autograd step, kept as the reference the tests compare against.

On CPU (float32/float64, with the C kernels built) `SeedGRU` and L-CIL's teacher-forced
decoder run the whole recurrence in one compiled call instead (`lcil.models.sequence`);
these Python loops run elsewhere (CUDA, the "ce" decoder, no C compiler), a step's
elementwise work (`_gates`, `_gate_gradients`) still fused into one C loop per direction
where `lcil.models.cell` can take the tensors. All agree to float rounding.
`FeedbackRecurrence` is the same for a decoder whose next input is computed from its own
output (teacher forcing), with its read-out layer folded in.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeAlias

import torch
from torch import nn

from lcil.models import cell
from lcil.models.layers import fill_bias, fill_weight
from lcil.models.sequence import EncoderSequence, rz_folded, sequence_usable

Feedback: TypeAlias = Callable[[int, torch.Tensor | None], torch.Tensor]
"""A decoder's next input `x_t = feedback(t, out_{t−1})` (`out_{−1}` = None)."""


def active_prefix(lengths: torch.Tensor | None, L: int, N: int) -> list[int]:
    """Rows each of `L` steps must compute: 1 + the last row index still inside a sequence.

    `lengths (S, N)` or `(N,)` (None: all `L`). Rows sorted by length, longest first, make
    this the number of rows some seed still needs at step t; any order is correct.
    """
    if lengths is None:
        return [N] * L
    longest = lengths.amax(0) if lengths.dim() == 2 else lengths
    # Longest length at or after each row: step t needs every row up to the last one whose
    # suffix still reaches past t.
    suffix = torch.flip(torch.cummax(torch.flip(longest, [0]), 0).values, [0])
    return (suffix.unsqueeze(0) > torch.arange(L, device=lengths.device).unsqueeze(1)).sum(1).tolist()


class SeedGRU(nn.Module):
    """`S` independent single-layer, unidirectional GRUs (`nn.GRU(input_size, hidden_size)`)."""

    def __init__(self, n_seeds: int, input_size: int, hidden_size: int) -> None:
        super().__init__()
        self.input_size, self.hidden_size = input_size, hidden_size
        H3 = 3 * hidden_size
        self.w_ih = nn.Parameter(torch.empty(n_seeds, input_size, H3))
        self.w_hh = nn.Parameter(torch.empty(n_seeds, hidden_size, H3))
        self.b_ih = nn.Parameter(torch.empty(n_seeds, 1, H3))
        self.b_hh = nn.Parameter(torch.empty(n_seeds, 1, H3))

    def init_seed(self, s: int, gen: torch.Generator, scheme: str) -> None:
        # nn.GRU's default: every parameter uniform in ±1/√hidden.
        bound = 1.0 / math.sqrt(self.hidden_size)
        fill_weight(self.w_ih[s], bound, gen, scheme)
        fill_weight(self.w_hh[s], bound, gen, scheme)
        fill_bias(self.b_ih[s], bound, gen, scheme)
        fill_bias(self.b_hh[s], bound, gen, scheme)

    @torch.no_grad()
    def load_torch_gru(self, s: int, gru: nn.GRU) -> None:
        """Copy a one-layer `nn.GRU`'s weights into seed slice `s`."""
        if (
            gru.num_layers != 1
            or gru.bidirectional
            or gru.input_size != self.input_size
            or gru.hidden_size != self.hidden_size
        ):
            raise ValueError("load_torch_gru needs a one-layer unidirectional nn.GRU of the same sizes")
        self.w_ih[s] = gru.get_parameter("weight_ih_l0").t()
        self.w_hh[s] = gru.get_parameter("weight_hh_l0").t()
        self.b_ih[s, 0] = gru.get_parameter("bias_ih_l0")
        self.b_hh[s, 0] = gru.get_parameter("bias_hh_l0")

    def cell(self, gi: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
        """One step from projected inputs `gi (S, N, 3H)` (`x W_ih + b_ih`) and state `h (S, N, H)` (plain autograd)."""
        H = self.hidden_size
        gh = torch.baddbmm(self.b_hh, h, self.w_hh)
        gi_rz, gi_n = gi.split((2 * H, H), -1)
        gh_rz, gh_n = gh.split((2 * H, H), -1)
        r, z = torch.sigmoid(gi_rz + gh_rz).chunk(2, -1)
        n = torch.tanh(gi_n + r * gh_n)
        return n + z * (h - n)

    def forward(
        self,
        x: torch.Tensor,
        lengths: torch.Tensor | None = None,
        h0: torch.Tensor | None = None,
        return_outputs: bool = False,
    ) -> tuple[torch.Tensor | None, torch.Tensor]:
        """Run over right-padded sequences.

        `x (S, N, L, in)`; `lengths (S, N)` or `(N,)` number of real steps (None: all
        `L`); `h0 (S, N, H)` (None: zeros). Returns `(outputs, h_last)`: `outputs
        (S, N, L, H)` if `return_outputs` (else None; steps past a length repeat the last
        state), `h_last (S, N, H)` the state after each sequence's last real step.
        Rows ordered longest first compute fewest steps (see `active_prefix`).
        """
        S, N, L, _ = x.shape
        if lengths is not None:
            lengths = lengths.expand(S, N) if lengths.dim() == 1 else lengths
        h = x.new_zeros(S, N, self.hidden_size) if h0 is None else h0
        prefix = active_prefix(lengths, L, N)
        fn = EncoderSequence if sequence_usable(x, h, self.w_ih) else GRURecurrence
        outs, h_last = fn.apply(
            x.transpose(1, 2).contiguous(), h, self.w_ih, self.w_hh, self.b_ih, self.b_hh, lengths, prefix
        )
        if not return_outputs:
            return None, h_last
        if lengths is not None:  # past its length a row's output repeats its last state
            live = torch.arange(L, device=x.device).view(1, L, 1, 1) < lengths.view(S, 1, N, 1)
            outs = torch.where(live, outs, h_last.unsqueeze(1))
        return outs.transpose(1, 2), h_last


# --- the recurrence, forward and backward --------------------------------------------------


def _with_ones(x: torch.Tensor) -> torch.Tensor:
    """`[x | 1]` along the last dimension: a product with `[W; b]` then adds the bias for free."""
    return torch.cat([x, x.new_ones(*x.shape[:-1], 1)], -1)


StepSaved: TypeAlias = torch.Tensor | tuple[torch.Tensor, torch.Tensor, torch.Tensor]
"""What `_gates` keeps of a step for the backward: the kernel's `[r | z | n | q]`, or `(rz, n, q)`."""


def _gates(
    gx: torch.Tensor,
    gh: torch.Tensor,
    h: torch.Tensor,
    b_hn: torch.Tensor,
    h_out: torch.Tensor,
    gx_add: torch.Tensor | None = None,
) -> StepSaved:
    """One GRU step without autograd, the new state written into `h_out`.

    `gx (S, n, 3H)` the input's share `x W_ih + b_ih + [b_hr, b_hz, 0]` (plus `gx_add` if
    given), `gh (S, n, 3H)` the state's `h W_hh`. Returns what the backward needs: with the
    fused kernel (`lcil.models.cell`), one `(S, n, 4H)` tensor `[r | z | n | q]`; else
    compact tensors `(rz, n, q)` (so the step's wider temporaries are freed and reused while
    in cache). `q = ghn r (1 − r)` with `ghn = h W_hn + b_hn`, formed here where its factors
    are still in cache rather than from memory in the backward.
    """
    H = h.shape[-1]
    if cell.usable(gx, gh, h, b_hn, h_out, *(() if gx_add is None else (gx_add,))):
        saved = h.new_empty(*h.shape[:-1], 4 * H)
        cell.forward(gx, gx_add, gh, b_hn, h, h_out, saved)
        return saved
    if gx_add is not None:
        gx = gx + gx_add
    rz = torch.add(gx[..., : 2 * H], gh[..., : 2 * H]).sigmoid_()
    r = rz[..., :H]
    ghn = torch.add(gh[..., 2 * H :], b_hn)
    n = torch.addcmul(gx[..., 2 * H :], r, ghn).tanh_()
    torch.lerp(n, h, rz[..., H:], out=h_out)  # n + z (h − n)
    return rz, n, ghn.mul_(torch.addcmul(r, r, r, value=-1))


def _gate_gradients(
    saved: StepSaved, dh: torch.Tensor, d: torch.Tensor | None, h_new: torch.Tensor, g: torch.Tensor
) -> torch.Tensor:
    """Step t's gate gradients written into `g (S, n, 4H)` from `dh = ∂/∂h_{t+1}` and what
    `_gates` saved; returns `dh z (+ d)`, the state before's gradient except through `W_hh`."""
    H = dh.shape[-1]
    if not isinstance(saved, tuple):  # the fused kernel's [r | z | n | q]
        if cell.usable(dh, saved, h_new, g, *(() if d is None else (d,))):
            base = dh.new_empty(dh.shape)
            cell.backward(dh, d, saved, h_new, g, base)
            return base
        saved = saved[..., : 2 * H], saved[..., 2 * H : 3 * H], saved[..., 3 * H :]
    rz, n, q = saved
    r, z = rz[..., :H], rz[..., H:]
    # h' = n + z (h − n):  ∂/∂pre_n = (1 − z)(1 − n²), ∂/∂pre_z = (h − n) z (1 − z)
    # = (h' − n)(1 − z), ∂pre_n/∂pre_r = ghn r (1 − r) = q, ∂pre_n/∂ghn = r.
    a = torch.addcmul(dh, dh, z, value=-1)
    dpre_n = torch.addcmul(a, a * n, n, value=-1, out=g[..., 3 * H :])
    torch.mul(a, h_new - n, out=g[..., 2 * H : 3 * H])
    torch.mul(dpre_n, q, out=g[..., H : 2 * H])
    torch.mul(dpre_n, r, out=g[..., :H])
    return dh * z if d is None else torch.addcmul(d, dh, z)


class _Grads:
    """Running sums of one recurrence's parameter gradients, added to at every backward step.

    `w_hh (S, H, O + 3H)`: a read-out's weight `(S, H, O)` (none for O = 0), then `w_hh`'s
    with columns in the order n, r, z (both are products with the same state); `w_x
    (S, D+1, 4H)` of the inputs with a ones column against all four gate-gradient columns
    (its last row: their sums, the biases' gradients; its other rows' last 3H columns: the
    input weights'); with `per_row`, `rows (S, N, 3H)` each row's input-share gradient.
    """

    def __init__(self, S: int, N: int, D: int, H: int, O: int, per_row: bool, like: torch.Tensor) -> None:
        self.w_hh = like.new_zeros(S, H, O + 3 * H)
        self.w_x = like.new_zeros(S, D + 1, 4 * H)
        self.rows = like.new_zeros(S, N, 3 * H) if per_row else None
        self.H, self.O = H, O

    def add(self, g: torch.Tensor, x: torch.Tensor) -> None:
        """The input's share of gate gradients `g (S, n, 4H)` for inputs `x (S, n, D+1)`."""
        self.w_x.baddbmm_(x.transpose(1, 2), g)
        if self.rows is not None:
            self.rows[:, : g.shape[1]].add_(g[..., self.H :])

    def d_w_out(self) -> torch.Tensor:
        return self.w_hh[..., : self.O]

    def d_w_hh(self) -> torch.Tensor:
        H, O = self.H, self.O
        return torch.cat([self.w_hh[..., O + H :], self.w_hh[..., O : O + H]], -1)

    def d_w_x(self) -> torch.Tensor:
        return self.w_x[:, :-1, self.H :]

    def d_b_x(self) -> torch.Tensor:
        """Gradient of the input share's bias `(S, 1, 3H)`."""
        return self.w_x[:, -1:, self.H :]

    def d_b_hh(self) -> torch.Tensor:
        """`[Σ ∂pre_r, Σ ∂pre_z, Σ ∂ghn]`."""
        H = self.H
        return torch.cat([self.w_x[:, -1:, H : 3 * H], self.w_x[:, -1:, :H]], -1)


def _backward_through_time(
    Hs: torch.Tensor,
    X: torch.Tensor,
    saved: list[StepSaved | None],
    w_hh: torch.Tensor,
    prefix: list[int],
    grads: _Grads,
    inject: Callable[[int, int], torch.Tensor | None] | None = None,
    d_out: torch.Tensor | None = None,
    w_out: torch.Tensor | None = None,
    w_x: torch.Tensor | None = None,
    dX: torch.Tensor | None = None,
) -> torch.Tensor:
    """Back-propagate a GRU recurrence through time, accumulating into `grads`.

    `Hs (S, L+1, N, H)` the states (index 0: h0, t+1: after step t), `X (S, L, N, D+1)`
    each step's inputs with a ones column, `saved[t]` over step t's
    `prefix[t]` rows (`_gates`' result). Gradient reaching the states from outside the recurrence, either
    `inject(t, m)`: that of the state after step t, `(S, m, H)` for its first
    `m = prefix[t]` rows, a fresh tensor (or None: none); or a read-out `out_t = h_t W_out
    + b` of every state with gradient `d_out (S, L, N, O)`: its products ride along with
    the recurrent ones (`grads` built with that O). With `dX (S, L, N, D)`, the inputs'
    gradient is written there (needs `w_x (S, D, 3H)`). Returns the gradient of h0.
    """
    S, L1, N, H = Hs.shape
    L = L1 - 1
    O = 0 if d_out is None else d_out.shape[-1]
    # Rows of w_hhᵀ in the order of the gate gradients' first 3H columns: n, r, z, behind
    # w_outᵀ's: one product back-propagates the recurrence and the read-out of a state.
    w_t = torch.cat([w_hh[..., 2 * H :], w_hh[..., : 2 * H]], -1).transpose(1, 2)
    if O == 0:
        w_cat = w_t.contiguous()
    else:
        assert w_out is not None, "a read-out's gradient d_out needs its weight w_out"
        w_cat = torch.cat([w_out.transpose(1, 2), w_t], 1)
    w_t = w_cat[:, O:]
    # Where the inputs' gradient goes, and the weight it comes back through.
    input_grad = None
    if dX is not None:
        assert w_x is not None, "the inputs' gradient dX needs their weight w_x"
        input_grad = dX, w_x.transpose(1, 2).contiguous()
    hs, xs = Hs.unbind(1), X.unbind(1)
    d_outs: tuple[torch.Tensor, ...] = () if d_out is None else d_out.unbind(1)  # read only where O > 0
    # One step's [∂out_{t−1} | gate gradients], reused (stays in cache).
    scratch = Hs.new_empty(S, N, O + 4 * H)
    d_w_out_extra = None
    dh: torch.Tensor | None
    if O:
        m = prefix[L - 1]
        dh = torch.bmm(d_outs[L - 1][:, :m], w_cat[:, :O])
        d_w_out_extra = torch.bmm(hs[L][:, :m].transpose(1, 2), d_outs[L - 1][:, :m])
    else:
        assert inject is not None, "without a read-out, gradient reaches the states only through inject"
        dh = inject(L - 1, prefix[L - 1])
    for t in range(L - 1, -1, -1):
        n_t = prefix[t]
        m = prefix[t - 1] if t > 0 else N  # rows of the state before step t that are needed
        d = inject(t - 1, m) if inject is not None and t > 0 else None
        if n_t == 0 or dh is None:  # nothing reached this step: its input state gets only `d`
            dh = d
            continue
        step = saved[t]
        assert step is not None  # `_gates` ran on every step with rows (n_t > 0)
        lhs = scratch[:, :n_t]
        g = lhs[..., O:]
        base = _gate_gradients(step, dh, None if d is None else d[:, :n_t], hs[t + 1][:, :n_t], g)
        grads.add(g, xs[t][:, :n_t])
        if input_grad is not None:
            dX_all, w_x_t = input_grad
            torch.bmm(g[..., H:], w_x_t, out=dX_all[:, t, :n_t])
        h_prev = hs[t][:, :n_t].transpose(1, 2)
        if O and t > 0:  # the state before step t is read out as out_{t−1}
            lhs[..., :O] = d_outs[t - 1][:, :n_t]
            lhs, w, acc = lhs[..., : O + 3 * H], w_cat, grads.w_hh
        else:
            lhs, w, acc = g[..., : 3 * H], w_t, grads.w_hh[..., O:]
        acc.baddbmm_(h_prev, lhs)
        # The state before step t: through the recurrence (its first n_t rows) plus `d`.
        carry = torch.baddbmm(base, lhs, w)
        if m == n_t:
            dh = carry
        elif O:  # rows step t skipped get only their read-out's gradient
            dh = dh.new_empty(S, m, H)
            dh[:, :n_t] = carry
            dh_rest, hs_rest = d_outs[t - 1][:, n_t:m], hs[t][:, n_t:m]
            torch.bmm(dh_rest, w_cat[:, :O], out=dh[:, n_t:])
            assert d_w_out_extra is not None  # started above wherever there is a read-out (O > 0)
            d_w_out_extra.baddbmm_(hs_rest.transpose(1, 2), dh_rest)
        else:
            dh = dh.new_zeros(S, m, H) if d is None else d
            dh[:, :n_t] = carry
    if O:
        assert d_w_out_extra is not None  # started above wherever there is a read-out (O > 0)
        grads.w_hh[..., :O] += d_w_out_extra
    return dh if dh is not None else Hs.new_zeros(S, N, H)


class GRURecurrence(torch.autograd.Function):
    """`h_t = GRU(x_t, h_{t−1})` over right-padded rows; hand-written backward.

    Inputs: `x (S, L, N, D)` time-major, `h0 (S, N, H)`, `w_ih`, `w_hh`, `b_ih`, `b_hh`,
    `lengths (S, N)` or None (all `L`), `prefix` (`active_prefix`). Outputs: the states
    after each step `(S, L, N, H)` (a row's entries past its length are not its state)
    and the state after each row's last step `(S, N, H)`.
    """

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
        S, L, N, _ = x.shape
        H = h0.shape[-1]
        X = _with_ones(x)
        w_x = torch.cat([w_ih, b_ih + rz_folded(b_hh)], 1)  # [W_ih; b_ih + (b_hr, b_hz, 0)]
        b_hn = b_hh[..., 2 * H :]
        Hs = x.new_empty(S, L + 1, N, H)
        Hs[:, 0] = h0
        saved: list[StepSaved | None] = []
        for t in range(L):
            n_t = prefix[t]
            if n_t == 0:
                saved.append(None)
                continue
            h = Hs[:, t, :n_t]
            saved.append(_gates(torch.bmm(X[:, t, :n_t], w_x), torch.bmm(h, w_hh), h, b_hn, Hs[:, t + 1, :n_t]))
        if lengths is None:
            h_last = Hs[:, L].clone()
        else:
            h_last = Hs.gather(1, lengths.view(S, 1, N, 1).expand(S, 1, N, H)).squeeze(1)
        ctx.saved, ctx.prefix = saved, prefix
        ctx.save_for_backward(X, Hs, w_ih, w_hh, lengths)
        return Hs[:, 1:], h_last

    @staticmethod
    def backward(ctx: Any, d_outs: torch.Tensor | None, d_last: torch.Tensor | None) -> tuple[torch.Tensor | None, ...]:
        X, Hs, w_ih, w_hh, lengths = ctx.saved_tensors
        S, L1, N, H = Hs.shape
        L, D = L1 - 1, w_ih.shape[1]
        # Per step, read only where both d_last and lengths are given.
        ends: tuple[torch.Tensor, ...] = ()
        has_end: list[bool] = []
        if d_last is not None and lengths is not None:
            # ends[:, t] = 1 where a row's last real step is t: d_last enters its state there.
            is_end = (lengths.unsqueeze(1) == torch.arange(1, L + 1, device=lengths.device).view(1, L, 1)).unsqueeze(-1)
            has_end = is_end.flatten(2).any(-1).any(0).tolist()
            ends = is_end.to(Hs.dtype).unbind(1)

        def inject(t: int, m: int) -> torch.Tensor | None:
            d = None
            if d_last is not None:
                if lengths is None:
                    d = d_last[:, :m].clone() if t == L - 1 else None
                elif has_end[t]:
                    d = d_last[:, :m] * ends[t][:, :m]
            if d_outs is not None:
                d = d_outs[:, t, :m].clone() if d is None else d.add_(d_outs[:, t, :m])
            return d

        grads = _Grads(S, N, D, H, 0, False, Hs)
        dX = X.new_zeros(S, L, N, D) if ctx.needs_input_grad[0] else None
        dh0 = _backward_through_time(Hs, X, ctx.saved, w_hh, ctx.prefix, grads, inject, w_x=w_ih, dX=dX)
        ctx.saved = None
        return dX, dh0, grads.d_w_x(), grads.d_w_hh(), grads.d_b_x(), grads.d_b_hh(), None, None


@dataclass
class TeacherForcing:
    """A decoder feedback given as data, the fast path of `FeedbackRecurrence`.

    `x_0 = 0`; for t ≥ 1, `x_t` is the true previous word `target[:, t − 1]` where
    `teach[:, t]` is 1, else the decoder's own raw output `out_{t−1}`. Written straight into
    the recurrence's input buffer by one `lerp` per step, exact for 0/1 weights.
    """

    target: torch.Tensor
    """(S, L, N, D) the words, time-major."""
    teach: torch.Tensor | None
    """(S, ≥L) float 0/1 per seed and step (None: never, i.e. free-running)."""

    def __call__(self, t: int, out: torch.Tensor | None) -> torch.Tensor:
        """`x_t` as a plain feedback function would return it."""
        x = self.target.new_empty(
            self.target.shape[0], self.target.shape[2] if out is None else out.shape[1], self.target.shape[3]
        )
        self.write(t, out, x)
        return x

    def __post_init__(self) -> None:
        # Per-step views, taken once.
        self._words = self.target.unbind(1)
        self._weights = None if self.teach is None else self.teach.view(*self.teach.shape, 1, 1).unbind(1)

    def write(self, t: int, out: torch.Tensor | None, x: torch.Tensor) -> None:
        if t == 0:
            x.zero_()
            return
        assert out is not None  # every step after the first has the previous one's output
        if self._weights is None:
            x.copy_(out)
        else:
            torch.lerp(out, self._words[t - 1][:, : x.shape[1]], self._weights[t], out=x)


class FeedbackRecurrence(torch.autograd.Function):
    """A GRU decoder with a linear read-out whose next input comes from outside the graph.

    `h_t = GRU(x_t W_x + gi_fixed, h_{t−1})`, `out_t = h_t W_out + b_out`, where
    `x_t = feedback(t, out_{t−1})` (`out_{−1}` = None) is treated as a constant: the true
    previous word (teacher forcing) or the decoder's own detached output. `out_{t−1}` has
    the `prefix[t]` rows step t computes; `feedback` returns `(S, ≥prefix[t], D)`, or is a
    `TeacherForcing`.
    Gradients flow to `gi_fixed (S, N, 3H)` (the context's share of the input, plus
    `b_ih`), `h0`, `w_x`, `w_hh`, `b_hh`, `w_out (S, H, O)` and `b_out (S, 1, O)`.
    Returns `(S, L, N, O)`, zero on rows a step skipped.
    """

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
        feedback: Feedback,
        L: int,
        prefix: list[int],
    ) -> torch.Tensor:
        S, N, H = h0.shape
        D, O = w_x.shape[1], w_out.shape[-1]
        Hs = h0.new_empty(S, L + 1, N, H)
        Hs[:, 0] = h0
        X = h0.new_empty(S, L, N, D + 1)
        X[..., D] = 1
        outs = h0.new_zeros(S, L, N, O)
        gf, b_hn = gi_fixed + rz_folded(b_hh), b_hh[..., 2 * H :]
        w_ho = torch.cat([w_hh, w_out], -1)  # a state's recurrent product and read-out in one
        hs, xs, os = Hs.unbind(1), X.unbind(1), outs.unbind(1)
        saved: list[StepSaved | None] = []
        out: torch.Tensor | None = None
        teacher = feedback if isinstance(feedback, TeacherForcing) else None
        for t in range(L):
            n_t = prefix[t]
            if n_t == 0:
                saved.append(None)
                continue
            h = hs[t][:, :n_t]
            if t == 0:
                gh = torch.bmm(h, w_hh)
            else:  # out_{t−1} on the rows step t − 1 computed, fed back on this step's
                m = prefix[t - 1]
                p = torch.bmm(hs[t][:, :m], w_ho)
                out = torch.add(p[..., 3 * H :], b_out, out=os[t - 1][:, :m])[:, :n_t]
                gh = p[:, :n_t, : 3 * H]
            x = xs[t][:, :n_t, :D]
            if teacher is not None:
                teacher.write(t, out, x)
            else:
                x.copy_(feedback(t, out)[:, :n_t])
            saved.append(_gates(torch.bmm(x, w_x), gh, h, b_hn, hs[t + 1][:, :n_t], gf[:, :n_t]))
        m = prefix[L - 1]
        torch.baddbmm(b_out, hs[L][:, :m], w_out, out=os[L - 1][:, :m])
        ctx.saved, ctx.prefix = saved, prefix
        ctx.save_for_backward(w_x, w_hh, w_out, X, Hs)
        return outs

    @staticmethod
    def backward(ctx: Any, d_out: torch.Tensor) -> tuple[torch.Tensor | None, ...]:
        w_x, w_hh, w_out, X, Hs = ctx.saved_tensors
        S, L, N, O = d_out.shape
        H, D = Hs.shape[-1], w_x.shape[1]
        d_out = d_out.contiguous()
        grads = _Grads(S, N, D, H, O, True, Hs)
        dh0 = _backward_through_time(Hs, X, ctx.saved, w_hh, ctx.prefix, grads, d_out=d_out, w_out=w_out)
        ctx.saved = None
        # Only the rows each step computed read out b_out (a skipped row's output is a zero).
        live = torch.arange(N, device=d_out.device) < torch.tensor(ctx.prefix, device=d_out.device).view(L, 1)
        d_b_out = (d_out * live.view(1, L, N, 1)).view(S, L * N, O).sum(1, keepdim=True)
        return (
            grads.rows,
            dh0,
            grads.d_w_x(),
            grads.d_w_hh(),
            grads.d_b_hh(),
            grads.d_w_out(),
            d_b_out,
            None,
            None,
            None,
        )


class FeedbackGRU:
    """`FeedbackRecurrence` over every row and step:
    `apply(gi_fixed, h0, w_x, w_hh, b_hh, w_out, b_out, feedback, L)`."""

    @staticmethod
    def apply(
        gi_fixed: torch.Tensor,
        h0: torch.Tensor,
        w_x: torch.Tensor,
        w_hh: torch.Tensor,
        b_hh: torch.Tensor,
        w_out: torch.Tensor,
        b_out: torch.Tensor,
        feedback: Feedback,
        L: int,
    ) -> torch.Tensor:
        return FeedbackRecurrence.apply(gi_fixed, h0, w_x, w_hh, b_hh, w_out, b_out, feedback, L, [h0.shape[1]] * L)
