"""Bridges to the tools researchers already use: `minari_dataset.py` writes the expert's
demonstrations as a Minari dataset (`lcil export --format minari`)."""
