"""The learners of the thesis, every seed of an algorithm batched in one model.

`MODELS` maps a model family to its class; which family an algorithm id uses is the
registry's (`lcil.registry.ALGORITHMS`: `"elcil-f"` and `"lcil-f"` are EL-CIL and L-CIL
whose encoder the trainer freezes). `model_class(algo)` returns the class behind an
algorithm id; `build_model(spec)` builds from a saved `ModelSpec`.
"""

from __future__ import annotations

from lcil.models.base import (
    HEADINGS,
    SENTENCE_LOSSES,
    STATE_INPUTS,
    ModelSpec,
    SeedPolicyNet,
    SentenceTable,
    unique_per_seed,
)
from lcil.models.bc import BC
from lcil.models.cil import CIL
from lcil.models.elcil import ELCIL
from lcil.models.film import FiLMCIL
from lcil.models.gru import SeedGRU
from lcil.models.layers import INIT_SCHEMES
from lcil.models.lcil import LCIL
from lcil.models.lcilwm import LCILWM
from lcil.models.stcil import STCIL
from lcil.registry import UnknownAlgorithmError, get_algorithm

#: Model family of every model name.
MODELS: dict[str, type[SeedPolicyNet]] = {
    "bc": BC,
    "cil": CIL,
    "elcil": ELCIL,
    "lcil": LCIL,
    "stcil": STCIL,
    "film": FiLMCIL,
    "lcilwm": LCILWM,
}


def family(algo: str) -> str:
    """Model family ("bc", "cil", "elcil", "lcil") of an algorithm id (the registry's record);
    `UnknownAlgorithmError` lists the valid ids."""
    return get_algorithm(algo).family


def model_class(algo: str) -> type[SeedPolicyNet]:
    return MODELS[family(algo)]


def build_model(spec: ModelSpec) -> SeedPolicyNet:
    # A spec names its model family (an algorithm id in checkpoints of old).
    cls = MODELS[spec.algo] if spec.algo in MODELS else model_class(spec.algo)
    return cls(spec)


__all__ = [
    "BC",
    "CIL",
    "ELCIL",
    "HEADINGS",
    "INIT_SCHEMES",
    "LCIL",
    "LCILWM",
    "MODELS",
    "SENTENCE_LOSSES",
    "STATE_INPUTS",
    "STCIL",
    "FiLMCIL",
    "ModelSpec",
    "SeedGRU",
    "SeedPolicyNet",
    "SentenceTable",
    "UnknownAlgorithmError",
    "build_model",
    "family",
    "model_class",
    "unique_per_seed",
]
