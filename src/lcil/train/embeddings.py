"""The pretrained encoder's sentence embeddings of a run, computed once and kept in its folder.

ST-CIL reads every sentence through a frozen all-MiniLM-L6-v2 (`lcil.lang.encoder`). The
encoder never trains, so each distinct sentence is embedded once, before the first epoch,
and cached in the run folder (`RunDir.sentence_embeddings`): a resumed run, a DAgger
round or a policy loaded later reuses them, and training costs what the action network
costs.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from lcil.lang.encoder import SentenceEncoder, default_encoder
from lcil.models.base import SentenceTable
from lcil.train.rundir import RunDir


def _encoder() -> SentenceEncoder:

    return default_encoder()


def embed_sentences(
    sentences: Sequence[str], run: RunDir | None = None, encoder: SentenceEncoder | None = None
) -> np.ndarray:
    """(n, 384) float32 embeddings of `sentences`, read from `run`'s cache where present;
    new ones are computed and added to the cache."""
    cached = run.load_sentence_embeddings() if run is not None else {}
    missing = [s for s in dict.fromkeys(sentences) if s not in cached]
    if missing:
        enc = encoder or _encoder()
        cached.update(zip(missing, enc.encode(missing)))
        if run is not None:
            run.save_sentence_embeddings(cached)
    if not sentences:
        return np.zeros((0, 384), np.float32)
    return np.stack([cached[s] for s in sentences]).astype(np.float32)


def with_sentence_embeddings(
    table: SentenceTable, sentences: Sequence[str], run: RunDir | None = None, encoder: SentenceEncoder | None = None
) -> SentenceTable:
    """`table` (whose rows are `sentences`) with `sentence_embeddings` filled in."""
    emb = torch.from_numpy(embed_sentences(list(sentences), run, encoder)).to(table.vectors.device)
    table.sentence_embeddings = emb
    return table
