# @package _global_
# Gymnasium's MountainCar-v0 with Sutton & Barto's tile coding (8 tilings of 8x8 tiles) and
# their step size α = 0.5/8, greedy (ε = 0, no Gibbs part). success = terminated (the car reached
# the flag); the 200-step TimeLimit truncates and bootstraps: env.kwargs.max_episode_steps=10000
# gives S&B's (practically) unlimited episodes. All runs step in one batched env with
# Gymnasium's dynamics and seeding (vector=native, torch_homing.envs.mountain_car_batched);
# vector=sync steps Gymnasium's own envs, with the same results on the CPU.
defaults:
  - /env_schema@env
  - override /tuning: none   # its own settings below, not the homing world's tuning
env:
  name: mountaincar
  id: torch_homing/MountainCar-v0  # gym.make: Gymnasium's env; make_vec: the batched twin
  homing: false
  features_key: observation  # the raw [position, velocity]; the trainer computes φ from it
  features:
    kind: tile_coding
    n_tilings: 8
    tiles: [8]
    low: null                # null: the observation space's bounds [-1.2, -0.07] .. [0.6, 0.07]
    high: null
  kwargs:
    max_episode_steps: 200   # gymnasium's TimeLimit (truncation: bootstraps)
  eval_kwargs: {}
alpha0: 0.0625
epsilon0: 0.0
gibbs_weight: 0.0
vector: native
