# The MuJoCo visual homing world (envs/khepera_homing_v0.py; docs/env.md). These are the env's
# own defaults, listed so that any of them can be overridden, e.g. env.kwargs.psi_upper=0.96.
defaults:
  - /env_schema@_here_
name: khepera_homing
id: torch_homing/KheperaHoming-v0
homing: true
features_key: features
kwargs:
  camera_width: 80
  camera_height: 60
  bin_size: 3            # b: B = round(256/b) + 1 = 86 bins per channel
  feature_strips: 1      # 1: the paper's whole-view histograms; S > 1: S vertical strips (bearing)
  n_views: 3             # m stored home views
  nrb_reduce: max        # max over views of the per-view NRB (SPEC §2), or mean (eq. 48)
  # psi_upper, psi_lower (termination, home-at-perspective): set by the tuning, not here
  # (tuning=table1: the env's own 0.997 / 0.95; default and calibrated: the paper's 0.96 / 0.94)
  max_episode_steps: 1000  # truncation (not termination): bootstraps
  # where training episodes start: train (the fixed training start, home not visible) |
  # random (the free floor) | mix (random with probability +env.kwargs.start_mix, 0.5, else
  # train) | curriculum (within +env.kwargs.curriculum_steps, 30, route steps of home, plus
  # +env.kwargs.curriculum_growth, 10, per episode that homes); docs/env.md
  start: train
  kidnap_step: null
  reactive: true         # the IR layer overrides the policy near walls
  sigma2_freeze_after: null
  forward_speed: 0.075   # m/s: 7.5 mm per 0.1 s step
  turn_rate: 43.0        # deg/s of Left/Right_Forward: 4.3 deg per step
eval_kwargs:
  start: random
