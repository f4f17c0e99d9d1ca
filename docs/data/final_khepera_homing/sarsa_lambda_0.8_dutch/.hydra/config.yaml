algo:
  name: sarsa_lambda_${algo.lam}
  form: fixed
  lam: 0.8
  bounds: clip
  xi: 0.01
  trace: dutch
  reading: gradient
  lambda_from: null
  update_rows: null
env:
  name: khepera_homing
  id: torch_homing/KheperaHoming-v0
  homing: true
  features_key: features
  features:
    kind: none
    n_tilings: 8
    tiles:
    - 8
    centers:
    - 5
    sigma: null
    low: null
    high: null
    sparse: false
  kwargs:
    psi_upper: 0.96
    psi_lower: 0.94
    camera_width: 80
    camera_height: 60
    bin_size: 3
    n_views: 3
    nrb_reduce: max
    max_episode_steps: ${final.domains.${env.name}.max_episode_steps}
    start: train
    kidnap_step: null
    reactive: true
    sigma2_freeze_after: null
    forward_speed: 0.075
    turn_rate: 43.0
  eval_kwargs:
    start: random
logger:
  name: csv
  backend: csv
  csv: true
  project: torch-homing
  offline: false
  tracking_uri: null
  sample_episodes:
  - 1
  - -2
  - -1
  sample_runs: []
  plots: false
eval:
  episodes: ${final.domains.${env.name}.eval_episodes}
  epsilon: null
  random_starts: true
  theta: per_run
  best_window: 50
  success_steps:
  - 175
  - 185
  kidnap_step: 60
study:
  alphas: []
  seeds_per_alpha: 1
  divergence_bound: 1000000000000.0
  domains: {}
final:
  best: /work/exp3/outputs/study_best_nine.csv
  domains:
    mountaincar:
      runs: 30
      episodes: 50
      max_episode_steps: 1000
      vector: native
      eval_episodes: 0
    acrobot:
      runs: 30
      episodes: 50
      max_episode_steps: 500
      vector: native
      eval_episodes: 0
    khepera_homing:
      runs: 10
      episodes: 500
      max_episode_steps: 1000
      vector: sync
      eval_episodes: 100
episodes: ${final.domains.${env.name}.episodes}
runs: ${final.domains.${env.name}.runs}
seed: 1000
device: cpu
dtype: float32
alpha0: ${final_alpha0:${final.best},${algo}}
n0: 0.75
epsilon0: 0.05
n0_epsilon: 0.5
tau: 1.0
gamma: 1.0
gibbs_weight: 0.0
bias: false
feature_centering: true
centering_bias: rms
vector: ${final.domains.${env.name}.vector}
vector_workers: 0
pipeline: true
torch_threads: 1
checkpoint_every: 5
resume: auto
stop_after_episodes: null
progress: false
