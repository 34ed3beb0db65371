"""Evaluation: offline metrics, closed-loop rollouts, BLEU, t-SNE and statistics.

Kept import-light (no torch here): import the submodule you need, e.g.
`from lcil.evaluate.bleu import sentence_bleu, corpus_bleu`.
"""
