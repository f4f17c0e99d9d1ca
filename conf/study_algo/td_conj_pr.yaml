# @package _global_
# TD-conj(0), the pr form of eq. 54, `gradient` reading (SPEC §1; used by +experiment=param_study).
defaults:
  - override /algo: td_conj_pr
