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
        """`x W_ih + b_ih` for a whole `(S, N, L, in)` sequence at once → `(S, N, L, 3H)`."""
        S, N, L, D = x.shape
        return torch.baddbmm(self.b_ih, x.reshape(S, N * L, D), self.w_ih).view(S, N, L, -1)

    def cell(self, gi: torch.Tensor, h: torch.Tensor) -> torch.Tensor:
        """One step from projected inputs `gi (S, N, 3H)` and state `h (S, N, H)`."""
        H = self.hidden_size
        gh = torch.baddbmm(self.b_hh, h, self.w_hh)
        rz = torch.sigmoid(gi[..., : 2 * H] + gh[..., : 2 * H])
        r, z = rz[..., :H], rz[..., H:]
        n = torch.tanh(gi[..., 2 * H :] + r * gh[..., 2 * H :])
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
        if lengths is not None:
            lengths = lengths.expand(S, N) if lengths.dim() == 1 else lengths
            # live[t] is True while step t is a real token of that sequence.
            live = (torch.arange(L, device=x.device).view(L, 1, 1, 1) < lengths.unsqueeze(-1)).unbind(0)
        outputs = []
        for t in range(L):
            h_new = self.cell(gi[:, :, t], h)
            h = h_new if lengths is None else torch.where(live[t], h_new, h)
            if return_outputs:
                outputs.append(h)
        return (torch.stack(outputs, 2) if return_outputs else None), h
