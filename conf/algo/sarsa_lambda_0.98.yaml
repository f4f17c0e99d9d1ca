# Sarsa(0.98): the fixed-λ baseline at the λ that learns to home with dutch traces
# (docs/learning.md, runs 27 and 30); what bare `homing-train` runs (tuning=default).
defaults:
  - sarsa_lambda
lam: 0.98
