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
`(3H, in)`; `load_torch_gru` converts). The input projection of a whole sequence is
one batched matrix product; only the recurrent product runs step by step.

Variable lengths: sequences are right-padded; past a sequence's length the hidden
state is carried over unchanged, so the final state is the state after the last real
token and padding never changes it.

## Speed

Recording a dozen tiny autograd nodes per time step made autograd's bookkeeping, not
arithmetic, the cost of a step. The recurrence is therefore one `torch.autograd.Function`
(`GRURecurrence`) with a hand-written backward: the forward loop runs without a graph and
keeps each step's gates; the backward loop back-propagates through time with ~20 fused
elementwise ops and one small product per step, and forms the recurrent weight
gradient, summed over all steps, in **one** batched product at the end. The input
projection of the whole sequence stays an ordinary (autograd) batched product. `cell`
is the plain autograd step, kept as the reference the tests compare against.
`FeedbackGRU` is the same for a decoder whose next input is computed from its own
output (teacher forcing), with its read-out layer folded in.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from lcil.models.layers import fill_bias, fill_weight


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
        if gru.num_layers != 1 or gru.bidirectional or gru.input_size != self.input_size or gru.hidden_size != self.hidden_size:
            raise ValueError("load_torch_gru needs a one-layer unidirectional nn.GRU of the same sizes")
        self.w_ih[s] = gru.weight_ih_l0.t()
        self.w_hh[s] = gru.weight_hh_l0.t()
        self.b_ih[s, 0] = gru.bias_ih_l0
        self.b_hh[s, 0] = gru.bias_hh_l0

    def project_inputs(self, x: torch.Tensor) -> torch.Tensor:
        """`x W_ih + b_ih` for a whole `(S, N, L, in)` sequence in one product → `(S, L, N, 3H)` (time-major)."""
        S, N, L, D = x.shape
        xt = x.transpose(1, 2).reshape(S, L * N, D)
        return torch.baddbmm(self.b_ih, xt, self.w_ih).view(S, L, N, -1)

    def cell(self, gi: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
        """One step from projected inputs `gi (S, N, 3H)` and state `h (S, N, H)` (plain autograd)."""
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
        """
        S, N, L, _ = x.shape
        gi = self.project_inputs(x)
        h = x.new_zeros(S, N, self.hidden_size) if h0 is None else h0
        live = None
        if lengths is not None:
            lengths = lengths.expand(S, N) if lengths.dim() == 1 else lengths
            # live[:, t] is 1 while step t is a real token of that sequence, else 0.
            live = (torch.arange(L, device=x.device).view(1, L, 1) < lengths.unsqueeze(1)).unsqueeze(-1).to(x.dtype)
        outputs, h_last = GRURecurrence.apply(gi, h, self.w_hh, self.b_hh, live)
        return (outputs.transpose(1, 2) if return_outputs else None), h_last


def _step(gi: torch.Tensor, h: torch.Tensor, w_hh: torch.Tensor, b_hh: torch.Tensor):
    """One GRU step without autograd; returns the new state and what the backward needs."""
    H = h.shape[-1]
    gh = torch.baddbmm(b_hh, h, w_hh)
    rz = torch.sigmoid(gi[..., : 2 * H] + gh[..., : 2 * H])
    r, z = rz[..., :H], rz[..., H:]
    ghn = gh[..., 2 * H :]
    n = torch.tanh(torch.addcmul(gi[..., 2 * H :], r, ghn))
    return torch.lerp(n, h, z), (h, r, z, n, ghn)  # lerp(n, h, z) = n + z (h − n)


def _backward_through_time(dH: torch.Tensor | None, dh: torch.Tensor, saved: list, w_hh: torch.Tensor,
                           live: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Gradients of a GRU recurrence from per-step state gradients.

    `dH (S, L, N, H)`: gradient reaching each step's output state (None: none);
    `dh (S, N, H)`: gradient of the final state; `saved[t] = (h_prev, r, z, n, ghn)`;
    `live (S, L, N, 1)` float 0/1 or None. Returns (d gi `(S, L, N, 3H)`, d h0, d w_hh, d b_hh).

    Step by step on small contiguous tensors (they stay in cache: forming the factors of
    all steps at once as big tensors, or writing into strided slices of one buffer,
    measured slower on this CPU).
    """
    L = len(saved)
    S, N, H = dh.shape
    w_hh_t = w_hh.transpose(1, 2)
    g_h: list[torch.Tensor] = [None] * L  # type: ignore[list-item]
    g_n: list[torch.Tensor] = [None] * L  # type: ignore[list-item]
    for t in range(L - 1, -1, -1):
        h_prev, r, z, n, ghn = saved[t]
        if dH is not None:
            dh = dh + dH[:, t]
        if live is not None:  # a padding step copied h: its gradient passes straight through
            d_new = dh * live[:, t]
            carry, dh = dh - d_new, d_new
        # h' = n + z (h − n):  ∂/∂pre_n = (1 − z)(1 − n²), ∂/∂pre_z = (h − n) z (1 − z),
        # ∂pre_n/∂pre_r = ghn r (1 − r), ∂pre_n/∂ghn = r; products shared to save ops.
        omz = 1 - z
        a = dh * omz
        dpre_n = torch.addcmul(a, a * n, n, value=-1)
        dpre_z = dh * (h_prev - n) * (z * omz)
        dpre_r = dpre_n * ghn * torch.addcmul(r, r, r, value=-1)
        g = torch.cat([dpre_r, dpre_z, dpre_n * r], -1)
        g_h[t], g_n[t] = g, dpre_n
        dh = torch.baddbmm(dh * z, g, w_hh_t)
        if live is not None:
            dh = dh + carry
    dgh = torch.stack(g_h, 1)
    dgi = torch.cat([dgh[..., : 2 * H], torch.stack(g_n, 1)], -1)
    h_prev_all = torch.stack([sv[0] for sv in saved], 1).reshape(S, L * N, H)
    flat = dgh.reshape(S, L * N, 3 * H)
    return dgi, dh, torch.bmm(h_prev_all.transpose(1, 2), flat), flat.sum(1, keepdim=True)


class GRURecurrence(torch.autograd.Function):
    """`h_t = GRU(gi_t, h_{t−1})` where step t is live, else `h_t = h_{t−1}`; hand-written backward.

    Inputs: `gi (S, L, N, 3H)` projected inputs, `h0 (S, N, H)`, `w_hh (S, H, 3H)`,
    `b_hh (S, 1, 3H)`, `live (S, L, N, 1)` float 0/1 or None. Outputs: `(S, L, N, H)`
    states after each step, and the final state `(S, N, H)`. The selection is
    `lerp(h_{t−1}, h_new, live)`, exact for a 0/1 weight (cheaper than `where` here).
    """

    @staticmethod
    def forward(ctx, gi, h0, w_hh, b_hh, live):
        h, saved, outs = h0, [], []
        for t in range(gi.shape[1]):
            h_new, sv = _step(gi[:, t], h, w_hh, b_hh)
            h = h_new if live is None else torch.lerp(h, h_new, live[:, t])
            saved.append(sv)
            outs.append(h)
        ctx.saved, ctx.live = saved, live
        ctx.save_for_backward(w_hh)
        return torch.stack(outs, 1), h

    @staticmethod
    def backward(ctx, d_outs, d_last):
        (w_hh,) = ctx.saved_tensors
        dh = torch.zeros_like(ctx.saved[0][0]) if d_last is None else d_last
        dgi, dh0, dw, db = _backward_through_time(d_outs, dh, ctx.saved, w_hh, ctx.live)
        ctx.saved = None
        return dgi, dh0, dw, db, None


class FeedbackGRU(torch.autograd.Function):
    """A GRU decoder with a linear read-out whose next input comes from outside the graph.

    `h_t = GRU(x_t W_x + gi_fixed, h_{t−1})`, `out_t = h_t W_out + b_out`, where
    `x_t = feedback(t, out_{t−1})` (`out_{−1}` = None) is treated as a constant: the true
    previous word (teacher forcing) or the decoder's own detached output. Gradients flow to
    `gi_fixed (S, N, 3H)` (the context's share of the input, plus b_ih), `h0`, `w_x`,
    `w_hh`, `b_hh`, `w_out (S, H, O)` and `b_out (S, 1, O)`. Returns `(S, L, N, O)`.
    """

    @staticmethod
    def forward(ctx, gi_fixed, h0, w_x, w_hh, b_hh, w_out, b_out, feedback, L):
        h, out, saved, xs, hs, outs = h0, None, [], [], [], []
        for t in range(L):
            x = feedback(t, out)
            h, sv = _step(torch.baddbmm(gi_fixed, x, w_x), h, w_hh, b_hh)
            out = torch.baddbmm(b_out, h, w_out)
            saved.append(sv)
            xs.append(x)
            hs.append(h)
            outs.append(out)
        ctx.saved = saved
        ctx.save_for_backward(w_x, w_hh, w_out, torch.stack(xs, 1), torch.stack(hs, 1))
        return torch.stack(outs, 1)

    @staticmethod
    def backward(ctx, d_out):
        w_x, w_hh, w_out, X, Hs = ctx.saved_tensors
        S, L, N, O = d_out.shape
        H = Hs.shape[-1]
        flat = d_out.reshape(S, L * N, O)
        d_w_out = torch.bmm(Hs.reshape(S, L * N, H).transpose(1, 2), flat)
        d_b_out = flat.sum(1, keepdim=True)
        dH = torch.bmm(flat, w_out.transpose(1, 2)).view(S, L, N, H)
        dgi, dh0, dw_hh, db_hh = _backward_through_time(dH, torch.zeros_like(Hs[:, 0]), ctx.saved, w_hh, None)
        ctx.saved = None
        d_w_x = torch.bmm(X.reshape(S, L * N, -1).transpose(1, 2), dgi.reshape(S, L * N, 3 * H))
        return dgi.sum(1), dh0, d_w_x, dw_hh, db_hh, d_w_out, d_b_out, None, None
