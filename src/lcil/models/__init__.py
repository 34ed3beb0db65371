"""The learners of the thesis, every seed of an algorithm batched in one model.

`ALGOS` lists the algorithm names the trainer and CLI accept; `model_class(algo)` returns
the model family behind one (`"elcil-f"` and `"lcil-f"` are EL-CIL and L-CIL whose encoder
the trainer freezes). `build_model(spec)` builds from a saved `ModelSpec`.
"""

from __future__ import annotations

from lcil.models.base import HEADINGS, SENTENCE_LOSSES, ModelSpec, SeedPolicyNet, SentenceTable, unique_per_seed
from lcil.models.bc import BC
from lcil.models.cil import CIL
from lcil.models.elcil import ELCIL
from lcil.models.gru import SeedGRU
from lcil.models.layers import INIT_SCHEMES
from lcil.models.lcil import LCIL

#: Model family of every model name.
MODELS: dict[str, type[SeedPolicyNet]] = {"bc": BC, "cil": CIL, "elcil": ELCIL, "lcil": LCIL}
#: Algorithm name → model family name.
ALGOS: dict[str, str] = {"bc": "bc", "cil": "cil", "elcil": "elcil", "lcil": "lcil", "elcil-f": "elcil", "lcil-f": "lcil"}


class UnknownAlgorithmError(KeyError):
    """An algorithm name that is not in `ALGOS`."""

    def __str__(self) -> str:
        return str(self.args[0])


def family(algo: str) -> str:
    """Model family ("bc", "cil", "elcil", "lcil") of an algorithm name."""
    try:
        return ALGOS[algo]
    except KeyError:
        raise UnknownAlgorithmError(f"unknown algorithm {algo!r}; valid: {', '.join(ALGOS)}") from None


def model_class(algo: str) -> type[SeedPolicyNet]:
    return MODELS[family(algo)]


def build_model(spec: ModelSpec) -> SeedPolicyNet:
    return model_class(spec.algo)(spec)


__all__ = [
    "ALGOS", "BC", "CIL", "ELCIL", "HEADINGS", "INIT_SCHEMES", "LCIL", "MODELS", "SENTENCE_LOSSES", "ModelSpec", "SeedGRU",
    "SeedPolicyNet", "SentenceTable", "UnknownAlgorithmError", "build_model", "family", "model_class", "unique_per_seed",
]
