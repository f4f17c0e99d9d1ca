algo:
  name: td_conj_hs
  form: hs
  lam: 0.0
  bounds: clip
  xi: 0.01
  trace: dutch
  reading: gradient
  lambda_from: null
  update_rows: null
env:
  name: acrobot
  id: torch_homing/Acrobot-v1
  homing: false
  features_key: observation
  features:
    kind: tile_coding
    n_tilings: 16
    tiles:
    - 2
    - 2
    - 2
    - 2
    - 3
    - 3
    centers:
    - 5
    sigma: null
    low: null
    high: null
    sparse: true
  kwargs:
    max_episode_steps: ${final.domains.${env.name}.max_episode_steps}
  eval_kwargs: {}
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
  best: /work/exp4/outputs/param_study/acrobot/report/study_best.csv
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
epsilon0: 0.0
n0_epsilon: 0.5
tau: 1.0
gamma: 1.0
gibbs_weight: 0.0
bias: false
feature_centering: false
centering_bias: rms
vector: ${final.domains.${env.name}.vector}
vector_workers: 0
pipeline: true
torch_threads: 1
checkpoint_every: 5
resume: auto
stop_after_episodes: null
progress: false
