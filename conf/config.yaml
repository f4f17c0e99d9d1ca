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
    # resume=<folder or checkpoint> continues in that folder (torch_homing.trainers.launch)
    dir: ${resume_run_dir:${resume},'outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${algo.name}'}
  # none when a job continues its own folder: .hydra/ keeps the record of how the run started
  output_subdir: ${resume_hydra_subdir:${resume},${hydra.runtime.output_dir}}
  callbacks:
    preflight:  # ranges, choices and a resume's settings, checked before anything is written
      _target_: torch_homing.trainers.launch.Preflight
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}_${algo.name}_seed${seed}
  job:
    chdir: false
