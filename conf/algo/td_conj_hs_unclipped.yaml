# hs form with no bounds: the raw λ of Theorem 1 (may diverge; for study only).
defaults:
  - algo_schema
name: td_conj_hs_unclipped
form: hs
bounds: none
reading: gradient   # SPEC §1: gradient | paper (λ from state features, θ(a_t) only)
