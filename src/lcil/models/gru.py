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
one batched matrix product (with `b_hr`, `b_hz` folded into its bias); only the
recurrent product runs step by step.

Variable lengths: sequences are right-padded. Every row runs to the longest sequence in
view and the final state of a row is read at its own length, so padding never changes
it; its steps past the length compute values nobody reads, and no gradient enters them.
Rows are best ordered by length, longest first: a step then only computes the prefix of
rows still inside some seed's sentence (`active_prefix`), so short sentences cost what
they are long, not what the longest one is.

## Speed

Recording a dozen tiny autograd nodes per time step made autograd's bookkeeping, not
arithmetic, the cost of a step. The recurrence is therefore one `torch.autograd.Function`
with a hand-written backward. The forward loop runs without a graph, writes each step's
state into one time-major buffer `(S, L+1, N, H)` and keeps its gates; the backward loop
writes each step's gate gradients into one buffer `(S, L, N, 4H)` laid out as
`[∂ghn, ∂pre_r, ∂pre_z, ∂pre_n]`, so that its first `3H` columns (in the order of
`w_hh`'s columns permuted to n, r, z) are what the recurrent product back-propagates and
its last `3H` are the gradient of the input projection, both without a copy; the weight
gradients, summed over all steps, are then **one** batched product each. No per-step
tensor is ever stacked or concatenated (copies of these buffers cost as much as the
arithmetic here), no bias is broadcast into a product, and a step's small tensors stay
in cache. `cell` is the plain autograd step, kept as the reference the tests compare
against. `FeedbackRecurrence` is the same for a decoder whose next input is computed from
its own output (teacher forcing), with its read-out layer folded in.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch
from torch import nn

from lcil.models.layers import fill_bias, fill_weight


def active_prefix(lengths: torch.Tensor | None, L: int, N: int) -> list[int]:
    """Rows each of `L` steps must compute: 1 + the last row index still inside a sequence.

    `lengths (S, N)` (None: all `L`). Rows sorted by length, longest first, make this the
    number of rows any seed still needs at step t; any order is correct.
    """
    if lengths is None:
        return [N] * L
    longest = lengths.amax(0) if lengths.dim() == 2 else lengths
    # Longest length at or after each row: the prefix of step t is every row before the
    # last one whose suffix still reaches past t.
    suffix = torch.flip(torch.cummax(torch.flip(longest, [0]), 0).values, [0])
    return (suffix.unsqueeze(0) > torch.arange(L, device=lengths.device).unsqueeze(1)).sum(1).tolist()


def fold_hidden_bias(b_ih: torch.Tensor, b_hh: torch.Tensor) -> torch.Tensor:
    """`b_ih + [b_hr, b_hz, 0]`: the r and z gates add both biases, so the input projection can."""
    H = b_hh.shape[-1] // 3
    return b_ih + torch.cat([b_hh[..., : 2 * H], torch.zeros_like(b_hh[..., 2 * H :])], -1)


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
        """`x W_ih + b_ih + [b_hr, b_hz, 0]` for a whole `(S, N, L, in)` sequence in one product → `(S, L, N, 3H)` (time-major)."""
        S, N, L, D = x.shape
        xt = x.transpose(1, 2).reshape(S, L * N, D)
        bias = fold_hidden_bias(self.b_ih, self.b_hh).expand(S, L * N, -1)
        return torch.baddbmm(bias, xt, self.w_ih).view(S, L, N, -1)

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
        H = self.hidden_size
        if lengths is not None:
            lengths = lengths.expand(S, N) if lengths.dim() == 1 else lengths
        gi = self.project_inputs(x)
        h = x.new_zeros(S, N, H) if h0 is None else h0
        prefix = active_prefix(lengths, L, N)
        outs, h_last = GRURecurrence.apply(gi, h, self.w_hh, self.b_hh[..., 2 * H :], lengths, prefix)
        if not return_outputs:
            return None, h_last
        if lengths is not None:  # past its length a row's output repeats its last state
            live = torch.arange(L, device=x.device).view(1, L, 1, 1) < lengths.view(S, 1, N, 1)
            outs = torch.where(live, outs, h_last.unsqueeze(1))
        return outs.transpose(1, 2), h_last


# --- the recurrence, forward and backward --------------------------------------------------


def _gates(gi: torch.Tensor, h: torch.Tensor, w_hh: torch.Tensor, b_hn: torch.Tensor, h_out: torch.Tensor):
    """One GRU step without autograd, the new state written into `h_out`.

    `gi (S, n, 3H)` projected inputs with `b_hr`, `b_hz` folded in. Returns what the
    backward needs: `(rz, n, ghn)`, `ghn = h W_hn + b_hn`.
    """
    H = h.shape[-1]
    gh = torch.bmm(h, w_hh)
    rz = torch.add(gi[..., : 2 * H], gh[..., : 2 * H]).sigmoid_()
    ghn = gh[..., 2 * H :].add_(b_hn)
    n = torch.addcmul(gi[..., 2 * H :], rz[..., :H], ghn).tanh_()
    torch.lerp(n, h, rz[..., H:], out=h_out)  # n + z (h − n)
    return rz, n, ghn


def _backward_through_time(dHs: torch.Tensor, Hs: torch.Tensor, saved: list, w_hh: torch.Tensor,
                           prefix: list[int]) -> torch.Tensor:
    """Back-propagate a GRU recurrence through time.

    `dHs (S, L+1, N, H)`: gradient reaching each state (index 0: h0, t+1: after step t);
    overwritten in place, at the end `dHs[:, 0]` is the gradient of h0. `Hs` the states
    (same layout), `saved[t] = (rz, n, ghn)` over step t's `prefix[t]` rows. Returns
    `G (S, L, N, 4H) = [∂ghn, ∂pre_r, ∂pre_z, ∂pre_n]` (zero on rows a step skipped):
    `G[..., :3H]` is the gradient of `h W_hh[n, r, z]`, `G[..., H:]` that of the
    projected inputs.
    """
    S, L1, N, H = dHs.shape
    L = L1 - 1
    G = dHs.new_empty(S, L, N, 4 * H)
    # Rows of w_hhᵀ in the order of G's columns: n, r, z.
    w_t = torch.cat([w_hh[..., 2 * H :], w_hh[..., : 2 * H]], -1).transpose(1, 2)
    for t in range(L - 1, -1, -1):
        n_t = prefix[t]
        if n_t < N:
            G[:, t, n_t:].zero_()
        if n_t == 0:
            continue
        rz, n, ghn = saved[t]
        r, z = rz[..., :H], rz[..., H:]
        dh = dHs[:, t + 1, :n_t]
        g = G[:, t, :n_t]
        # h' = n + z (h − n):  ∂/∂pre_n = (1 − z)(1 − n²), ∂/∂pre_z = (h − n) z (1 − z)
        # = (h' − n)(1 − z), ∂pre_n/∂pre_r = ghn r (1 − r), ∂pre_n/∂ghn = r.
        a = torch.addcmul(dh, dh, z, value=-1)
        dpre_n = torch.addcmul(a, a * n, n, value=-1, out=g[..., 3 * H :])
        torch.mul(a, Hs[:, t + 1, :n_t] - n, out=g[..., 2 * H : 3 * H])
        torch.mul(dpre_n * ghn, torch.addcmul(r, r, r, value=-1), out=g[..., H : 2 * H])
        torch.mul(dpre_n, r, out=g[..., :H])
        prev = dHs[:, t, :n_t]
        prev.addcmul_(dh, z).baddbmm_(g[..., : 3 * H], w_t)
    return G


def _weight_grads(Hs: torch.Tensor, G: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """`(d w_hh, d b_hn)` from states `(S, L+1, N, H)` and gate gradients `(S, L, N, 4H)`."""
    S, L, N, H4 = G.shape
    H = H4 // 4
    flat = G.view(S, L * N, H4)
    d_nrz = torch.bmm(Hs[:, :L].reshape(S, L * N, H).transpose(1, 2), flat[..., : 3 * H])
    return torch.cat([d_nrz[..., H:], d_nrz[..., :H]], -1), flat[..., :H].sum(1, keepdim=True)


class GRURecurrence(torch.autograd.Function):
    """`h_t = GRU(gi_t, h_{t−1})` over right-padded rows; hand-written backward.

    Inputs: `gi (S, L, N, 3H)` projected inputs (`b_hr`, `b_hz` folded in), `h0 (S, N, H)`,
    `w_hh (S, H, 3H)`, `b_hn (S, 1, H)`, `lengths (S, N)` or None (all `L`), `prefix`
    (`active_prefix`). Outputs: the states after each step `(S, L, N, H)` (a row's
    entries past its length are not its state) and the state after each row's last
    step `(S, N, H)`.
    """

    @staticmethod
    def forward(ctx, gi, h0, w_hh, b_hn, lengths, prefix):
        S, L, N, _ = gi.shape
        H = h0.shape[-1]
        Hs = gi.new_empty(S, L + 1, N, H)
        Hs[:, 0] = h0
        saved = []
        for t in range(L):
            n_t = prefix[t]
            if n_t < N:  # rows no seed needs: keep them finite for the weight gradient
                Hs[:, t + 1, n_t:].zero_()
            saved.append(_gates(gi[:, t, :n_t], Hs[:, t, :n_t], w_hh, b_hn, Hs[:, t + 1, :n_t]) if n_t else None)
        if lengths is None:
            h_last = Hs[:, L].clone()
        else:
            h_last = Hs.gather(1, lengths.view(S, 1, N, 1).expand(S, 1, N, H)).squeeze(1)
        ctx.saved, ctx.prefix = saved, prefix
        ctx.save_for_backward(Hs, w_hh, lengths)
        return Hs[:, 1:], h_last

    @staticmethod
    def backward(ctx, d_outs, d_last):
        Hs, w_hh, lengths = ctx.saved_tensors
        S, L1, N, H = Hs.shape
        dHs = Hs.new_zeros(S, L1, N, H)
        if d_outs is not None:
            dHs[:, 1:] = d_outs
        if d_last is not None:
            if lengths is None:
                dHs[:, -1] += d_last
            else:
                dHs.scatter_add_(1, lengths.view(S, 1, N, 1).expand(S, 1, N, H), d_last.unsqueeze(1))
        G = _backward_through_time(dHs, Hs, ctx.saved, w_hh, ctx.prefix)
        ctx.saved = None
        d_w_hh, d_b_hn = _weight_grads(Hs, G)
        return G[..., H:], dHs[:, 0], d_w_hh, d_b_hn, None, None


class FeedbackRecurrence(torch.autograd.Function):
    """A GRU decoder with a linear read-out whose next input comes from outside the graph.

    `h_t = GRU(x_t W_x + gi_fixed, h_{t−1})`, `out_t = h_t W_out + b_out`, where
    `x_t = feedback(t, out_{t−1})` (`out_{−1}` = None) is treated as a constant: the true
    previous word (teacher forcing) or the decoder's own detached output. `out_{t−1}` has
    the `prefix[t]` rows step t computes; `feedback` returns `(S, ≥prefix[t], D)`.
    Gradients flow to `gi_fixed (S, N, 3H)` (the context's share of the input, plus b_ih
    and `b_hr`, `b_hz`), `h0`, `w_x`, `w_hh`, `b_hn (S, 1, H)`, `w_out (S, H, O)` and
    `b_out (S, 1, O)`. Returns `(S, L, N, O)`, zero on rows a step skipped.
    """

    @staticmethod
    def forward(ctx, gi_fixed, h0, w_x, w_hh, b_hn, w_out, b_out, feedback, L, prefix):
        S, N, H = h0.shape
        D, O = w_x.shape[1], w_out.shape[-1]
        Hs = h0.new_empty(S, L + 1, N, H)
        Hs[:, 0] = h0
        X = h0.new_zeros(S, L, N, D)
        outs = h0.new_zeros(S, L, N, O)
        saved, out = [], None
        for t in range(L):
            n_t = prefix[t]
            if n_t < N:
                Hs[:, t + 1, n_t:].zero_()
            if n_t == 0:
                saved.append(None)
                continue
            h = Hs[:, t, :n_t]
            if t > 0:  # out_{t−1} on the rows step t − 1 computed, fed back on this step's
                m = prefix[t - 1]
                out = torch.bmm(Hs[:, t, :m], w_out, out=outs[:, t - 1, :m]).add_(b_out)[:, :n_t]
            x = X[:, t, :n_t]
            x.copy_(feedback(t, out)[:, :n_t])
            gi = torch.bmm(x, w_x).add_(gi_fixed[:, :n_t])
            saved.append(_gates(gi, h, w_hh, b_hn, Hs[:, t + 1, :n_t]))
        n_t = prefix[L - 1]
        torch.bmm(Hs[:, L, :n_t], w_out, out=outs[:, L - 1, :n_t]).add_(b_out)
        ctx.saved, ctx.prefix = saved, prefix
        ctx.save_for_backward(w_x, w_hh, w_out, X, Hs)
        return outs

    @staticmethod
    def backward(ctx, d_out):
        w_x, w_hh, w_out, X, Hs = ctx.saved_tensors
        S, L, N, O = d_out.shape
        H = Hs.shape[-1]
        flat = d_out.reshape(S, L * N, O)
        hs = Hs[:, 1:].reshape(S, L * N, H)
        d_w_out = torch.bmm(hs.transpose(1, 2), flat)
        d_b_out = flat.sum(1, keepdim=True)
        dHs = Hs.new_empty(S, L + 1, N, H)
        dHs[:, 0].zero_()
        torch.bmm(flat, w_out.transpose(1, 2), out=dHs[:, 1:].view(S, L * N, H))
        G = _backward_through_time(dHs, Hs, ctx.saved, w_hh, ctx.prefix)
        ctx.saved = None
        d_w_hh, d_b_hn = _weight_grads(Hs, G)
        dgi = G.view(S, L * N, 4 * H)[..., H:]
        d_w_x = torch.bmm(X.view(S, L * N, -1).transpose(1, 2), dgi)
        d_gi_fixed = G[..., H:].sum(1)
        return d_gi_fixed, dHs[:, 0], d_w_x, d_w_hh, d_b_hn, d_w_out, d_b_out, None, None, None


class FeedbackGRU:
    """`FeedbackRecurrence` with `nn.GRU`'s biases: `apply(gi_fixed, h0, w_x, w_hh, b_hh, w_out, b_out, feedback, L)`.

    `gi_fixed (S, N, 3H)` is the context's share of the input plus `b_ih`; returns
    `(S, L, N, O)` over all rows and steps.
    """

    @staticmethod
    def apply(gi_fixed, h0, w_x, w_hh, b_hh, w_out, b_out, feedback: Callable, L: int, prefix: list[int] | None = None):
        H = h0.shape[-1]
        gi = gi_fixed + torch.cat([b_hh[..., : 2 * H], torch.zeros_like(b_hh[..., 2 * H :])], -1)
        prefix = [h0.shape[1]] * L if prefix is None else prefix
        return FeedbackRecurrence.apply(gi, h0, w_x, w_hh, b_hh[..., 2 * H :], w_out, b_out, feedback, L, prefix)
