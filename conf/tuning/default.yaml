# @package _global_
# What bare `homing-train` runs: the configuration that learns to home in this world within
# about 10 minutes on 2 CPU cores (docs/learning.md, "Choosing the default"). It is
# tuning=calibrated with Sarsa(0.98) and true online (dutch) traces, because no TD-conj(0)
# configuration reached the bar (home in >= 80 % of evaluation episodes from the training start)
# in that search. Table 1 as printed, with the paper's Sarsa-conj(0) hs: tuning=table1.
# Any algorithm on these settings: e.g. `homing-train algo=td_conj_hs`.
defaults:
  - calibrated
  - override /algo: sarsa_lambda_0.98
eval:
  # The agent a user keeps: of the independent runs, the one whose last 50 training episodes
  # homed most often (ties: fewer steps). About one agent in four still loops after 150
  # episodes, and with per_run one such agent of two caps the share at 50 %; the training tail
  # picks the better agent of a pair in most cases (docs/learning.md, "Choosing the default").
  # Each agent's own evaluation: eval.theta=per_run.
  theta: best
  best_window: 50
  # the field's measure after learning: the evaluated agent on the published 100-start grid
  # (docs/benchmark.md; about a minute), its map in plots/catchment.png and TensorBoard
  catchment:
    enabled: true
