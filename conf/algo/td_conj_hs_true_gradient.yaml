# Hestenes–Stiefel written with the true gradient −2δg instead of the paper's g = 2δg: λ flips sign.
defaults:
  - algo_schema
name: td_conj_hs_true_gradient
form: hs_true_gradient
bounds: clip
reading: gradient   # SPEC §1: gradient | paper (λ from state features, θ(a_t) only)
