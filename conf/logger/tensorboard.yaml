# TensorBoard scalars, hparams and figures (torchrl TensorboardLogger, <run>/tb), plus the
# per-episode CSV table the report reads.
defaults:
  - /logger_schema@_here_
name: tensorboard
backend: tensorboard
csv: true
