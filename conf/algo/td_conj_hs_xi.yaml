# hs form with eq. 62's bound: λ > 1 becomes 1 − ξ (the paper notes this may help).
defaults:
  - algo_schema
name: td_conj_hs_xi
form: hs
bounds: xi
xi: 0.01
reading: gradient   # SPEC §1: gradient | paper (λ from state features, θ(a_t) only)
