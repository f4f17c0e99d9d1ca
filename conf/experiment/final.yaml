# @package _global_
# The final comparison of SPEC §6: every algorithm of the parameter study at its OWN best α₀
# (the study's study_best.csv), on fresh seeds, with the runs that make a verdict.
#   homing-train -m +experiment=final env=mountaincar \
#     final.best=docs/figures/param_study_mountaincar/study_best.csv    # 24 jobs, as the study's
#   homing-report outputs/final/mountaincar/<date>                       # final.md/.csv/.png
# One job per algorithm and trace kind (the study's +study_algo list; any subset by override,
# e.g. +study_algo=sarsa_lambda_0.9,td_conj_hs algo.trace=dutch), each ONE batch of `runs`
# independent runs at α₀ = that algorithm's best_alpha0, found by the label the study report gives
# the same algo config (torch_homing.trainers.labels). Pass the same env and tuning as the study:
# every setting but α₀ must be the study's. Before anything is written, the FinalCheck callback
# looks up every job: no final.best, no such file or no row for an algorithm stops the command
# (exit 2, naming the labels the table has); a best α₀ at its grid's edge is a warning.
#
# Seeds: seed=1000, env seeds 10,007,000 + run index; the study used seed=0 (env seeds from 0 on),
# so no run of the final meets a start state of the study that chose its α₀.
defaults:
  - override /logger: csv
  - _self_

seed: 1000
alpha0: ${final_alpha0:${final.best},${algo}}
runs: ${final.domains.${env.name}.runs}
episodes: ${final.domains.${env.name}.episodes}
env:
  kwargs:
    max_episode_steps: ${final.domains.${env.name}.max_episode_steps}
progress: false   # parallel jobs: one tqdm bar per job would interleave on the terminal
vector: ${final.domains.${env.name}.vector}
logger:
  plots: false    # the report draws the comparison
  sample_runs: []
eval:
  episodes: ${final.domains.${env.name}.eval_episodes}
  # each run evaluated with its own θ: the run is the unit of every interval and test (the mean
  # of independent runs' θ need not be a good Q function; conf/tuning/calibrated.yaml)
  theta: per_run

final:
  best: null      # required: final.best=<the study report>/study_best.csv
  domains:
    mountaincar:  # the study's scale (experiment/param_study.yaml), 30 runs per algorithm
      runs: 30
      episodes: 50
      max_episode_steps: 1000
      vector: native
      eval_episodes: 0   # the measure is learning itself (episodes 1..50), as in the study
    acrobot:
      runs: 30
      episodes: 50
      max_episode_steps: 500
      vector: native
      eval_episodes: 0
    khepera_homing:
      # the paper's scale: 10 runs x 500 episodes (the env's 1000-step cap), then the
      # after-learning evaluation from the training start, from random starts and kidnapped at
      # eval.kidnap_step (100 episodes per start, split over the runs). sync: the launcher runs
      # one job per core; on a machine with cores to spare, vector=workers
      runs: 10
      episodes: 500
      max_episode_steps: 1000
      vector: sync
      eval_episodes: 100

hydra:
  callbacks:
    final:  # every job's α₀ looked up before Hydra writes anything (lookup: torch_homing.trainers.final)
      _target_: torch_homing.trainers.launch.FinalCheck
  sweep:
    dir: outputs/final/${env.name}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${algo.name}_${algo.trace}   # one folder per algorithm and trace kind
  sweeper:
    params:
      +study_algo: sarsa_lambda_0,sarsa_lambda_0.4,sarsa_lambda_0.5,sarsa_lambda_0.8,sarsa_lambda_0.9,sarsa_lambda_0.95,td_conj_hs,td_conj_fr,td_conj_pr,td_conj_hs_paper,td_conj_fr_paper,td_conj_pr_paper
      algo.trace: accumulating,dutch
