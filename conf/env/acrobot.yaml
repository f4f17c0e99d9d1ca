# @package _global_
# Gymnasium's Acrobot-v1 with tile coding of its 6-d observation (cos θ1, sin θ1, cos θ2, sin θ2,
# θ1', θ2') and a greedy policy (ε = 0, no Gibbs part; Q starts at 0, which is optimistic), as
# Sutton (1996) and Sutton & Barto ran it with Sarsa(λ). 16 tilings: the power of 2 that gives
# the six dimensions distinct odd offsets (1, 3, ..., 11; 8 would repeat them). 2 tiles for each
# cos/sin (with the offsets: ~8 sectors of the circle, about S&B's 6 intervals per angle) and 3
# for each velocity: 16 · 3⁴ · 4² = 20,736 features per action, which keeps 256 runs' θ and
# traces in memory (finer grids over six dims grow as a power of 6). α = 0.2/16 (Sutton 1996:
# 0.2 over all tilings). success = terminated (the tip above the bar); the 500-step TimeLimit
# truncates and bootstraps. All runs step in one batched env (vector=native,
# torch_homing.envs.acrobot_batched); vector=sync steps Gymnasium's own, with the same results
# on the CPU.
defaults:
  - /env_schema@env
  - override /tuning: none   # its own settings below, not the homing world's tuning
env:
  name: acrobot
  id: torch_homing/Acrobot-v1  # gym.make: Gymnasium's env; make_vec: the batched twin
  homing: false
  features_key: observation
  features:
    kind: tile_coding
    n_tilings: 16
    tiles: [2, 2, 2, 2, 3, 3]
    low: null                # null: the observation space's bounds (±1, ±4π, ±9π)
    high: null
    # the learner reads and writes only the 16 active tiles (and the bias) of each u: at
    # 20,736 features it is ~1.7x faster per step than the dense products (whose sums' last
    # bits it does not reproduce; MountainCar, with 648, stays dense)
    binary_inputs: true
  kwargs:
    max_episode_steps: 500   # gymnasium's TimeLimit (truncation: bootstraps)
  eval_kwargs: {}
alpha0: 0.0125
epsilon0: 0.0
gibbs_weight: 0.0
vector: native
