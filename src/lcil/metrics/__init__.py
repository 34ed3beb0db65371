"""Pure numbers: statistics, intervals, BLEU and t-SNE (numpy and SciPy only, no torch).

Import the submodule you need, e.g. `from lcil.metrics.bleu import corpus_bleu`.
"""
