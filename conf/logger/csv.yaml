# No TensorBoard events: the per-episode CSV table, sample-episode files and torchrl's
# CSVLogger (every scalar in <run>/csv_logs/scalars/<tag>.csv, figures as PNG files).
defaults:
  - /logger_schema@_here_
name: csv
backend: csv
csv: true
