# Sarsa-conj(0), hs form, as the paper ran it (SPEC §1, reading=paper): λ from the state features
# φ_t, φ_{t-1} and the state trace Σ_a e_{t-1}(a), and only θ(a_t) moves (eq. 53/56).
defaults:
  - algo_schema
name: td_conj_hs_paper
form: hs
bounds: clip
reading: paper
