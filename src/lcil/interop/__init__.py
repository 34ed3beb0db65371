"""Bridges to the tools researchers already use: `replay.py` turns a demonstration into the
T + 1 observations of Minari and `imitation`, `minari_dataset.py` writes the expert's
demonstrations as a Minari dataset (`lcil export --format minari`; `lcil.train.demos` reads
one back into training, `lcil train --demos`), `tracking.py` mirrors a run's metrics to
TensorBoard and MLflow (`lcil train --log tensorboard,mlflow`)."""
