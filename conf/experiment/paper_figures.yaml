# @package _global_
# The comparison of the paper's sections 5–6 (Fig. 5–9): the eight algorithms of Fig. 8/9.
#   homing-train -m +experiment=paper_figures                     # reduced: ~30 min on 2 cores
#   homing-train -m +experiment=paper_figures preset=paper_scale  # Table 1's scale: 10 x 500
#   homing-report outputs/paper/<date>/*               # the figures, the table and report.md
defaults:
  - override /preset: reduced
  - override /tuning: table1  # Table 1 as printed, as before; tuning=calibrated for what learns
  - _self_

progress: false   # parallel jobs: one tqdm bar per job would interleave on the terminal
# The launcher already runs one job per core, so worker processes per job only add messages:
# 2 jobs of runs=10 on 2 cores made 1,785 agent-steps/s with sync envs against 1,663 with
# workers (docs/performance.md, "Why the code is the way it is"). On a SLURM node of its own a job does better with vector=workers.
vector: sync

hydra:
  sweep:
    dir: outputs/paper/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${algo.name}_seed${seed}   # one folder per algorithm, named for the report
  sweeper:
    params:
      # of the comparison algorithms (conf/study_algo/), the eight of Fig. 8/9
      +study_algo: sarsa_lambda_0,sarsa_lambda_0.4,sarsa_lambda_0.8,sarsa_lambda_0.9,sarsa_lambda_0.95,td_conj_hs,td_conj_fr,td_conj_pr
