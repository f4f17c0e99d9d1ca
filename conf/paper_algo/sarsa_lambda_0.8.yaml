# @package _global_
# Fig. 8/9's TD(λ) baseline with λ = 0.8: Sarsa(λ) on the same trainer (used by +experiment=paper).
defaults:
  - override /algo: sarsa_lambda
algo:
  lam: 0.8
