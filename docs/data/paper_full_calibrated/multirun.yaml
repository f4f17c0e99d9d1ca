hydra:
  run:
    dir: outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${algo.name}
  sweep:
    dir: /work/main/outputs/paper/full_calibrated
    subdir: ${algo.name}_seed${seed}
  launcher:
    _target_: hydra_plugins.hydra_joblib_launcher.joblib_launcher.JoblibLauncher
    n_jobs: -1
    backend: null
    prefer: processes
    require: null
    verbose: 0
    timeout: null
    pre_dispatch: 2*n_jobs
    batch_size: auto
    temp_folder: null
    max_nbytes: null
    mmap_mode: r
  sweeper:
    _target_: hydra._internal.core_plugins.basic_sweeper.BasicSweeper
    max_batch_size: null
    params:
      +paper_algo: sarsa_lambda_0,sarsa_lambda_0.4,sarsa_lambda_0.8,sarsa_lambda_0.9,sarsa_lambda_0.95,td_conj_hs,td_conj_fr,td_conj_pr
  help:
    app_name: ${hydra.job.name}
    header: '${hydra.help.app_name} is powered by Hydra.

      '
    footer: 'Powered by Hydra (https://hydra.cc)

      Use --hydra-help to view Hydra specific help

      '
    template: '${hydra.help.header}

      == Configuration groups ==

      Compose your configuration from those groups (group=option)


      $APP_CONFIG_GROUPS


      == Config ==

      Override anything in the config (foo.bar=value)


      $CONFIG


      ${hydra.help.footer}

      '
  hydra_help:
    template: 'Hydra (${hydra.runtime.version})

      See https://hydra.cc for more info.


      == Flags ==

      $FLAGS_HELP


      == Configuration groups ==

      Compose your configuration from those groups (For example, append hydra/job_logging=disabled
      to command line)


      $HYDRA_CONFIG_GROUPS


      Use ''--cfg hydra'' to Show the Hydra config.

      '
    hydra_help: ???
  hydra_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][HYDRA] %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
    root:
      level: INFO
      handlers:
      - console
    loggers:
      logging_example:
        level: DEBUG
    disable_existing_loggers: false
  job_logging:
    version: 1
    formatters:
      simple:
        format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
    handlers:
      console:
        class: logging.StreamHandler
        formatter: simple
        stream: ext://sys.stdout
      file:
        class: logging.FileHandler
        formatter: simple
        filename: ${hydra.runtime.output_dir}/${hydra.job.name}.log
    root:
      level: INFO
      handlers:
      - console
      - file
    disable_existing_loggers: false
  env: {}
  mode: MULTIRUN
  searchpath: []
  callbacks: {}
  output_subdir: .hydra
  overrides:
    hydra:
    - hydra.sweep.dir=/work/main/outputs/paper/full_calibrated
    - hydra.mode=MULTIRUN
    task:
    - +experiment=paper
    - preset=paper
    - tuning=calibrated
    - +paper_algo=td_conj_hs,sarsa_lambda_0.95,sarsa_lambda_0.9,sarsa_lambda_0.8,td_conj_fr,td_conj_pr,sarsa_lambda_0.4,sarsa_lambda_0
    - resume=auto
    - checkpoint_every=10
  job:
    name: train
    chdir: false
    override_dirname: +experiment=paper,+paper_algo=td_conj_hs,sarsa_lambda_0.95,sarsa_lambda_0.9,sarsa_lambda_0.8,td_conj_fr,td_conj_pr,sarsa_lambda_0.4,sarsa_lambda_0,checkpoint_every=10,preset=paper,resume=auto,tuning=calibrated
    id: ???
    num: ???
    config_name: config
    env_set: {}
    env_copy: []
    config:
      override_dirname:
        kv_sep: '='
        item_sep: ','
        exclude_keys: []
  runtime:
    version: 1.3.8
    version_base: '1.3'
    cwd: /work/runner
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: torch_homing.conf
      schema: pkg
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: ???
    choices:
      experiment: paper
      tuning: calibrated
      preset: paper
      logger: tensorboard
      env: khepera_homing
      algo: td_conj_hs
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: default
      hydra/hydra_logging: default
      hydra/hydra_help: default
      hydra/help: default
      hydra/sweeper: basic
      hydra/launcher: joblib
      hydra/output: default
  verbose: false
algo:
  name: td_conj_hs
  form: hs
  lam: 0.0
  bounds: clip
  xi: 0.01
  trace: dutch
  lambda_from: gradient
  update_rows: all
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
  kwargs:
    camera_width: 80
    camera_height: 60
    bin_size: 3
    n_views: 3
    nrb_reduce: max
    psi_upper: 0.96
    psi_lower: 0.94
    max_episode_steps: 1000
    start: train
    kidnap_step: null
    reactive: true
    sigma2_freeze_after: null
    forward_speed: 0.075
    turn_rate: 43.0
  eval_kwargs:
    start: random
logger:
  name: tensorboard
  tensorboard: true
  csv: true
  sample_episodes:
  - 1
  - -2
  - -1
  sample_runs:
  - 0
  plots: true
eval:
  episodes: 100
  epsilon: null
  random_starts: true
  theta: per_run
  success_steps:
  - 175
  - 185
episodes: 500
runs: 10
seed: 0
device: cpu
dtype: float32
alpha0: 0.01
n0: 0.75
epsilon0: 0.05
n0_epsilon: 0.5
tau: 1.0
gamma: 1.0
gibbs_weight: 0.0
bias: false
feature_centering: true
centering_bias: rms
vector: sync
vector_workers: 0
pipeline: true
torch_threads: 1
checkpoint_every: 10
resume: auto
stop_after_episodes: null
progress: false
