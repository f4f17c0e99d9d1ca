# @package _global_
# Table 1 as printed (α₀ = 2e-6, ε₀ = 0.5, ½ Gibbs + ½ ε-greedy, γ = 1) with the env's own
# defaults (ψ 0.997/0.95, calibrated so that only the home pose terminates). The default, so that
# what the paper specifies is what runs; in this world it does not learn to home (docs/learning.md).
