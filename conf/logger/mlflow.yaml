# MLflow (torchrl MLFlowLogger; pip install 'torch-homing[mlflow]'): experiment `project` at
# logger.tracking_uri (null: a file store in <run>/mlruns).
defaults:
  - /logger_schema@_here_
name: mlflow
backend: mlflow
csv: true
project: torch-homing
tracking_uri: null
