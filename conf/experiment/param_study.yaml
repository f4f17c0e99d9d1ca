# @package _global_
# The α parameter study of SPEC §6 (Sutton & Barto's Fig. 12.10 style): for every algorithm of
# the comparison, performance over the first N episodes against α₀ on a log grid.
#   homing-train -m +experiment=param_study env=mountaincar     # 24 jobs: 12 algorithms x 2 traces
#   homing-report outputs/param_study/mountaincar/<date>         # study.png, study_best.csv/.md
# One job per algorithm and trace kind; each job is ONE batch of len(alphas) x seeds_per_alpha
# independent runs, run r learning with α₀ = alphas[r // seeds_per_alpha] (the loss's per-run
# step_weight) from the env seed of index r % seeds_per_alpha (torch_homing.trainers.study).
# Scales and grids per domain live in study.domains, picked by env.name; any of them can be
# overridden (study.alphas=[0.05,0.1] study.seeds_per_alpha=2 episodes=5).
#
# Seeds: the study uses seed=0 (env seeds 0..seeds_per_alpha-1); the final comparison runs each
# algorithm at its best α with seed=1000 (env seeds from 10,007,000 on), never a study seed.
# A run whose θ diverges stops (its α is marked diverged in the report); the other runs go on.
defaults:
  - override /logger: csv
  - _self_

seed: 0
runs: ${study_runs:${study.alphas},${study.seeds_per_alpha}}
episodes: ${study.domains.${env.name}.episodes}
env:
  kwargs:
    max_episode_steps: ${study.domains.${env.name}.max_episode_steps}
progress: false   # parallel jobs: one tqdm bar per job would interleave on the terminal
# the launcher runs one job per core already, so no worker processes (see experiment/paper_figures.yaml)
vector: ${study.domains.${env.name}.vector}
logger:
  plots: false    # per-run figures of a hundred runs say nothing; the report draws the study
  sample_runs: []
eval:
  episodes: 0     # the study measures learning (episodes 1..N), as Fig. 12.10 does
  theta: per_run  # (the mean θ of runs with different α would mean nothing)

study:
  alphas: ${study.domains.${env.name}.alphas}
  seeds_per_alpha: ${study.domains.${env.name}.seeds_per_alpha}
  domains:
    mountaincar:
      # S&B Fig. 12.10: mean steps per episode over the first 50 episodes, 8 tilings of 8x8.
      # The cap: an episode of an early, still optimistic agent can take thousands of steps at
      # a small α; 1000 steps (5x a learned episode, ~150-200) bounds a bad α's cost and counts
      # the same for every algorithm (a truncation bootstraps, it is not a failure).
      episodes: 50
      max_episode_steps: 1000
      seeds_per_alpha: 20
      vector: native  # the batched native env: the same numbers as sync (tests/test_classic_batched.py)
      # α₀ x 8 tilings = 0.1 .. 3.2, x√2 apart (α decays to 0.44 α₀ by episode 50, eq. 60). A
      # pilot (x2 apart, 5 seeds, 20 episodes; docs/param_study.md) put the optimum of TD(0.9)
      # at 0.05 with accumulating traces (0.1 diverged) and at 0.2 with dutch ones (0.4
      # diverged), TD-conj hs's at 0.1-0.2: the x√2 steps resolve the region below divergence.
      alphas: [0.0125, 0.0177, 0.025, 0.0354, 0.05, 0.0707, 0.1, 0.141, 0.2, 0.283, 0.4]
    acrobot:
      # conf/env/acrobot.yaml: 16 tilings, α₀ = 0.2/16 (Gymnasium's 500-step limit). Smaller
      # than MountainCar's study because it costs ~30x more per step: θ and traces are
      # runs x 3 x 20,736 (MountainCar: x 648), ~0.1 s of CPU per step at 180 runs, and a job
      # takes up to 50 x 500 steps; 330 runs (11 α x 30) would take days on the shared 2 cores.
      # A pilot (3 seeds, 20 episodes, grid 0.003125 .. 0.1; docs/param_study.md) put TD(0.9)'s
      # optimum at 0.018-0.025 (accumulating; 0.05 and above fail) and 0.05-0.07 (dutch; 0.1
      # worse), about half of MountainCar's. The grid keeps x√2 steps over 0.00884 .. 0.141
      # (α₀ x 16 = 0.14 .. 2.3), one step past the pilot's optima on each side, 20 seeds per α.
      episodes: 50
      max_episode_steps: 500
      seeds_per_alpha: 20
      vector: native  # the batched native env (vector=native)
      alphas: [0.00884, 0.0125, 0.0177, 0.025, 0.0354, 0.05, 0.0707, 0.1, 0.141]
    khepera_homing:
      # a reduced scale (SPEC §6: the homing study at a reduced scale over every variant):
      # 4 seeds (a Mann-Whitney test of 4 against 4 can reach p < 0.05), 30 episodes of at most
      # 500 steps (3x the 162-step scripted route), α₀ x 1/4 .. 4 around the tuning's alpha0
      episodes: 30
      max_episode_steps: 500
      seeds_per_alpha: 4
      vector: sync
      alphas: ${study_grid:${alpha0},[0.25,0.5,1,2,4]}

hydra:
  sweep:
    dir: outputs/param_study/${env.name}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${algo.name}_${algo.trace}   # one folder per algorithm and trace kind
  sweeper:
    params:
      +study_algo: sarsa_lambda_0,sarsa_lambda_0.4,sarsa_lambda_0.5,sarsa_lambda_0.8,sarsa_lambda_0.9,sarsa_lambda_0.95,td_conj_hs,td_conj_fr,td_conj_pr,td_conj_hs_paper,td_conj_fr_paper,td_conj_pr_paper
      algo.trace: accumulating,dutch
