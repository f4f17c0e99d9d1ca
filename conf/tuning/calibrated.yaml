# @package _global_
# The settings that learn to home in this MuJoCo world (docs/learning.md, "The calibrated
# preset"), beside tuning=table1. Each line differs from the paper's Table 1 (or the env's
# default) for a measured reason:
env:
  kwargs:
    # The paper's ψ. The env's strict 0.997 terminates only within ~4 cm and 5° of a stored view:
    # near-random early behaviour never gets there, and not even Sarsa(λ) on the true pose learns
    # (the pose-oracle runs, docs/learning.md). 0.96 terminates within ~20 cm of home, never
    # beyond 30 cm (docs/env.md).
    psi_upper: 0.96
    psi_lower: 0.94
# Learn on φ − μ: the features' common mode (‖φ‖² ≈ 700 against ‖φ − μ‖² ≈ 13–20) caps any
# stable α so low that the informative directions learn hundreds of times too slowly.
feature_centering: true
centering_bias: rms
# α with centred features: α‖φ − μ‖² ≈ 0.1-0.2 per step (Table 1's 2e-6 was chosen for ‖φ‖²≈n/2).
alpha0: 0.01
# A nearly greedy ε-greedy policy, as for the pose oracle: Gibbs at τ = 1 on Q differences of
# 10-20 is greedy on noise, and ε₀ = 0.5 keeps the robot wandering for the first half of training.
epsilon0: 0.05
gibbs_weight: 0.0
# True online (dutch) traces: with accumulating ones, λ = 0.95-0.98 diverges at this α (runs 29
# and the first calibrated sweep), while high λ is what fits this world's values (LSTD, point 6).
algo:
  trace: dutch
eval:
  # independent runs learn different paths; the mean of their θ need not home (oracle run O1)
  theta: per_run
