# @package _global_
# DIAGNOSTIC, not vision: the homing world with the robot's true pose (x, y, yaw) as the input,
# tile-coded (8 tilings of 8x8x8 tiles) like MountainCar's. It asks whether the task itself (reward,
# termination, horizon, reactive layer) is learnable by Sarsa(λ) when the features are good, which
# separates "the task is too hard" from "the visual features are too poor" (docs/learning.md).
defaults:
  - /env_schema@env
  - override /tuning: none   # its own settings below, not the homing world's tuning
env:
  name: khepera_pose_oracle
  id: torch_homing/KheperaHoming-v0
  homing: true
  features_key: pose
  features:
    kind: tile_coding
    n_tilings: 8
    tiles: [8]
    low: [-0.575, -0.5, -3.1416]
    high: [0.575, 0.5, 3.1416]
  kwargs:
    observe_pose: true
    camera_width: 80         # still rendered: NRB decides reward and termination
    camera_height: 60
    psi_upper: 0.997
    psi_lower: 0.95
    max_episode_steps: 1000
  eval_kwargs:
    start: random
alpha0: 0.0625       # 0.5 / n_tilings, as for MountainCar
epsilon0: 0.05
gibbs_weight: 0.0
