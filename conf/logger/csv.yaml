# Only the per-episode CSV table and sample-episode files (no TensorBoard events).
defaults:
  - /logger_schema@_here_
name: csv
tensorboard: false
csv: true
