# @package _global_
# Table 1 as printed (α₀ = 2e-6, ε₀ = 0.5, ½ Gibbs + ½ ε-greedy, γ = 1: the schema's defaults)
# for the paper's Sarsa-conj(0) hs (the algo default), with the env's own ψ 0.997/0.95 (calibrated
# so that only the home pose terminates). In this world it does not learn to home
# (docs/learning.md). `tuning=table1 preset=paper_scale` is Table 1 at the paper's scale, and
# `tuning=table1 preset=quick` what bare homing-train ran before it learnt to home. (0.2.0's
# name: tuning=paper, accepted until 0.4.)
env:
  kwargs:
    psi_upper: 0.997
    psi_lower: 0.95
