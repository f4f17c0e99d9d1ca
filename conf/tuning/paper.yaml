# @package _global_
# Table 1 as printed (α₀ = 2e-6, ε₀ = 0.5, ½ Gibbs + ½ ε-greedy, γ = 1: the schema's defaults)
# for the paper's Sarsa-conj(0) hs (the algo default), with the env's own ψ 0.997/0.95 (calibrated
# so that only the home pose terminates). In this world it does not learn to home
# (docs/learning.md). `tuning=paper preset=paper` is Table 1 at the paper's scale, and
# `tuning=paper preset=quick` what bare homing-train ran before it learnt to home.
env:
  kwargs:
    psi_upper: 0.997
    psi_lower: 0.95
