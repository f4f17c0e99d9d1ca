# TensorBoard scalars and figures, plus the per-episode CSV table the report reads.
defaults:
  - /logger_schema@_here_
name: tensorboard
tensorboard: true
csv: true
