# @package _global_
# Gymnasium's CartPole-v1 with tile coding. Its velocities are unbounded in the observation
# space, so the bounds are explicit (values beyond them fall in the edge tiles). success =
# terminated, which for CartPole is a failure (the pole fell): read the steps instead.
defaults:
  - /env_schema@env
  - override /tuning: none   # its own settings below, not the homing world's tuning
env:
  name: cartpole
  id: CartPole-v1
  homing: false
  features_key: observation
  features:
    kind: tile_coding
    n_tilings: 8
    tiles: [4]
    low: [-2.4, -3.0, -0.21, -3.5]
    high: [2.4, 3.0, 0.21, 3.5]
  kwargs:
    max_episode_steps: 500   # gymnasium's TimeLimit (truncation: bootstraps)
  eval_kwargs: {}
alpha0: 0.0625  # 0.5 / n_tilings
epsilon0: 0.05
gibbs_weight: 0.0
