# Sarsa-conj(0) with the hs λ form of eq. 54, clipped to [0, 1] (eq. 61).
defaults:
  - algo_schema
name: td_conj_hs
form: hs
bounds: clip
reading: gradient   # SPEC §1: gradient | paper (λ from state features, θ(a_t) only)
