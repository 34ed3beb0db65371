"""Seed-batched layers: every parameter carries a leading seed dimension `S`.

All seeds of one algorithm train as **one** model. A layer here holds the weights of `S`
independent networks stacked along dimension 0 and applies them with batched matrix
products (`torch.baddbmm`) to inputs of shape `(S, B, features)`: seed `s` only ever sees
its own slice, so its gradients are those of a network trained alone.

## Initialisation

Each seed is initialised from its own `torch.Generator` (see `init_seed`), slice by
slice, so seed `s` gets the same weights whether it trains alone or with others.
Three schemes (`INIT_SCHEMES`):

- `"default"`: PyTorch's defaults — `nn.Linear`: weight and bias uniform in
  ±1/√fan_in; `nn.GRU`: all uniform in ±1/√hidden; batch norm γ = 1, β = 0.
- `"thesis"`: Table 6.1's N(0.1, 0.01) read with 0.01 as the standard deviation — every
  weight N(mean 0.1, std 0.01), every bias 0 (batch norm still γ = 1, β = 0).
- `"thesis-variance"`: the same notation read as N(μ, σ²), 0.01 the variance — every
  weight N(mean 0.1, std 0.1), every bias 0 (the reading `lcil.thesis` records).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

INIT_SCHEMES = ("default", "thesis", "thesis-variance")
#: Standard deviation of the weights under each Table 6.1 reading (mean 0.1, biases 0).
THESIS_WEIGHT_STD = {"thesis": 0.01, "thesis-variance": 0.1}


class InitError(ValueError):
    """An unknown initialisation scheme."""


def check_scheme(scheme: str) -> str:
    if scheme not in INIT_SCHEMES:
        raise InitError(f"unknown init scheme {scheme!r}; valid: {', '.join(INIT_SCHEMES)}")
    return scheme


@torch.no_grad()
def fill_weight(t: torch.Tensor, bound: float, gen: torch.Generator, scheme: str) -> None:
    """Fill one seed's weight slice: uniform ±`bound` ("default") or N(0.1, std) (a Table 6.1 reading)."""
    if check_scheme(scheme) in THESIS_WEIGHT_STD:
        t.normal_(0.1, THESIS_WEIGHT_STD[scheme], generator=gen)
    else:
        t.uniform_(-bound, bound, generator=gen)


@torch.no_grad()
def fill_bias(t: torch.Tensor, bound: float, gen: torch.Generator, scheme: str) -> None:
    """Fill one seed's bias slice: uniform ±`bound` ("default") or 0 (a Table 6.1 reading)."""
    if check_scheme(scheme) in THESIS_WEIGHT_STD:
        t.zero_()
    else:
        t.uniform_(-bound, bound, generator=gen)


class SeedLinear(nn.Module):
    """`S` independent `nn.Linear(in_features, out_features)`.

    weight `(S, in, out)` (transposed with respect to `nn.Linear`, so that `x @ W` needs no
    transpose), bias `(S, 1, out)`. Input `(S, B, in)` → output `(S, B, out)`; extra middle
    dimensions are flattened and restored.
    """

    def __init__(self, n_seeds: int, in_features: int, out_features: int, bias: bool = True) -> None:
        super().__init__()
        self.in_features, self.out_features = in_features, out_features
        self.weight = nn.Parameter(torch.empty(n_seeds, in_features, out_features))
        self.bias = nn.Parameter(torch.empty(n_seeds, 1, out_features)) if bias else None

    def init_seed(self, s: int, gen: torch.Generator, scheme: str) -> None:
        bound = 1.0 / math.sqrt(self.in_features)
        fill_weight(self.weight[s], bound, gen, scheme)
        if self.bias is not None:
            fill_bias(self.bias[s], bound, gen, scheme)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        shape = x.shape
        flat = x if x.dim() == 3 else x.reshape(shape[0], -1, shape[-1])
        y = torch.bmm(flat, self.weight) if self.bias is None else torch.baddbmm(self.bias, flat, self.weight)
        return y if x.dim() == 3 else y.view(*shape[:-1], self.out_features)


class SeedBatchNorm(nn.Module):
    """`S` independent `nn.BatchNorm1d(features)`: per-seed batch statistics and running stats.

    Same semantics as `nn.BatchNorm1d` (momentum 0.1, eps 1e-5, biased variance to
    normalise, unbiased variance in the running estimate): the `(S, B, F)` input is laid
    out as `(B, S·F)` so that one fused `F.batch_norm` call treats every (seed, feature)
    pair as its own channel.
    """

    running_mean: torch.Tensor
    running_var: torch.Tensor

    def __init__(self, n_seeds: int, features: int, momentum: float = 0.1, eps: float = 1e-5) -> None:
        super().__init__()
        self.features, self.momentum, self.eps = features, momentum, eps
        self.weight = nn.Parameter(torch.ones(n_seeds, features))
        self.bias = nn.Parameter(torch.zeros(n_seeds, features))
        self.register_buffer("running_mean", torch.zeros(n_seeds, features))
        self.register_buffer("running_var", torch.ones(n_seeds, features))

    @torch.no_grad()
    def init_seed(self, s: int, gen: torch.Generator, scheme: str) -> None:
        check_scheme(scheme)
        self.weight[s] = 1.0
        self.bias[s] = 0.0
        self.running_mean[s] = 0.0
        self.running_var[s] = 1.0

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        S, B, Fdim = x.shape
        flat = x.transpose(0, 1).reshape(B, S * Fdim)
        y = F.batch_norm(
            flat,
            self.running_mean.view(-1),
            self.running_var.view(-1),
            self.weight.view(-1),
            self.bias.view(-1),
            self.training,
            self.momentum,
            self.eps,
        )
        return y.view(B, S, Fdim).transpose(0, 1)


class SeedEmbeddingLinear(nn.Module):
    """`S` independent `nn.Linear(n_classes, out)` applied to one-hot vectors, by row lookup.

    `one_hot(i) @ W + b` is row `i` of `W` plus `b`, so a gather gives the same numbers as
    the matrix product without materialising the one-hot codes. Input: class ids `(S, B)`.
    """

    def __init__(self, n_seeds: int, n_classes: int, out_features: int) -> None:
        super().__init__()
        self.n_classes, self.out_features = n_classes, out_features
        self.weight = nn.Parameter(torch.empty(n_seeds, n_classes, out_features))
        self.bias = nn.Parameter(torch.empty(n_seeds, 1, out_features))

    def init_seed(self, s: int, gen: torch.Generator, scheme: str) -> None:
        bound = 1.0 / math.sqrt(self.n_classes)
        fill_weight(self.weight[s], bound, gen, scheme)
        fill_bias(self.bias[s], bound, gen, scheme)

    def forward(self, ids: torch.Tensor) -> torch.Tensor:
        S, B = ids.shape
        rows = torch.gather(self.weight, 1, ids.unsqueeze(-1).expand(S, B, self.out_features))
        return rows + self.bias


class SeedMLP(nn.Module):
    """`in → [hidden → batch norm → ReLU] × depth → out`, seed-batched; linear output head.

    A linear layer followed by batch norm has no bias: batch norm subtracts it again, so
    its gradient is pure rounding noise, which Adam (dividing by √v) would turn into a
    random walk of the bias and of batch norm's running mean.
    """

    def __init__(
        self, n_seeds: int, in_features: int, hidden: int, depth: int, out_features: int, batch_norm: bool
    ) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        width = in_features
        for _ in range(depth):
            layers.append(SeedLinear(n_seeds, width, hidden, bias=not batch_norm))
            if batch_norm:
                layers.append(SeedBatchNorm(n_seeds, hidden))
            layers.append(nn.ReLU())
            width = hidden
        self.hidden = nn.Sequential(*layers)
        self.head = SeedLinear(n_seeds, width, out_features)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.hidden(x))


class SeedFiLM(nn.Module):
    """`S` independent FiLM layers (Perez et al. 2018; BabyAI): `h ↦ h ⊙ (1 + γ(c)) + β(c)`.

    γ and β are one linear map of the conditioning vector `c (S, B, cond)`, per feature of
    `h (S, B, features)`. The scale is written `1 + γ` so that a zero map is the identity:
    with `identity_()` the layer passes `h` through unchanged, whatever `c` is.
    """

    def __init__(self, n_seeds: int, cond_features: int, features: int) -> None:
        super().__init__()
        self.features = features
        self.generator = SeedLinear(n_seeds, cond_features, 2 * features)

    @torch.no_grad()
    def identity_(self) -> SeedFiLM:
        """Zero γ and β for every seed: the layer becomes the identity."""
        assert self.generator.bias is not None  # made with one
        self.generator.weight.zero_()
        self.generator.bias.zero_()
        return self

    def scale_shift(self, cond: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(1 + γ, β), each `(S, B, features)`."""
        gamma, beta = self.generator(cond).split(self.features, dim=-1)
        return 1.0 + gamma, beta

    def forward(self, h: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        scale, shift = self.scale_shift(cond)
        return h * scale + shift
