# @package _global_
# TD(λ) baseline with λ = 0.5: Sarsa(λ) (used by +experiment=param_study).
defaults:
  - override /algo: sarsa_lambda
algo:
  lam: 0.5
