# @package _global_
# Fig. 8/9's TD-conj(0) with the hs λ form of eq. 54, clipped (used by +experiment=paper).
defaults:
  - override /algo: td_conj_hs
