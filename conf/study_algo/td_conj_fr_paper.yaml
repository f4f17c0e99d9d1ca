# @package _global_
# TD-conj(0), the fr form of eq. 54, `paper` reading (SPEC §1: λ from the state features and
# the state trace, only θ(a_t) moves; used by +experiment=param_study).
defaults:
  - override /algo: td_conj_fr
algo:
  name: td_conj_fr_paper
  reading: paper
