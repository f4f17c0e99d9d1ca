# The baseline: Sarsa(λ) with a fixed λ (set algo.lam; the paper tries 0, 0.4, 0.8, 0.9, 0.95).
defaults:
  - algo_schema
name: sarsa_lambda_${algo.lam}
form: fixed
lam: 0.9
reading: gradient   # SPEC §1: gradient | paper (λ from state features, θ(a_t) only)
