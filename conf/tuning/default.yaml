# @package _global_
# What bare `homing-train` runs: the configuration that learns to home in this world within
# about 10 minutes on 2 CPU cores (docs/learning.md, "Choosing the default"). It is
# tuning=calibrated with Sarsa(0.98) and true online (dutch) traces, because no TD-conj(0)
# configuration reached the bar (home in >= 80 % of evaluation episodes from the training start)
# in that search. Table 1 as printed, with the paper's Sarsa-conj(0) hs: tuning=paper.
# Any algorithm on these settings: e.g. `homing-train algo=td_conj_hs`.
defaults:
  - calibrated
  - override /algo: sarsa_lambda_0.98
