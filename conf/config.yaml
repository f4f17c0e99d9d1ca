# torch-homing trainer: the paper's Sarsa-conj(0) (hs form) with Table 1's settings.
# Every key is typed by torch_homing.config.TrainConfig: a typo fails at once.
defaults:
  - train_schema
  - algo: td_conj_hs
  - env: khepera_homing
  - logger: tensorboard
  - preset: quick
  - tuning: paper     # Table 1; tuning=calibrated: what learns in this world (docs/learning.md)
  # -m sweeps run their jobs in parallel processes, one per core (the joblib launcher's default
  # n_jobs=-1; set hydra.launcher.n_jobs=N to change it). Any other Hydra launcher is a config
  # choice: hydra/launcher=submitit_local or submitit_slurm (docs/cluster.md).
  - override hydra/launcher: joblib
  - _self_

hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${algo.name}
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}_${algo.name}_seed${seed}
  job:
    chdir: false
