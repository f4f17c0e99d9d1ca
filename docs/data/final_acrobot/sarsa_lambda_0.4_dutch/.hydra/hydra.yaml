hydra:
  run:
    dir: ${resume_run_dir:${resume},'outputs/${now:%Y-%m-%d}/${now:%H-%M-%S}_${algo.name}'}
  sweep:
    dir: /work/exp4/outputs/final/acrobot
    subdir: ${algo.name}_${algo.trace}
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
      +study_algo: sarsa_lambda_0,sarsa_lambda_0.4,sarsa_lambda_0.5,sarsa_lambda_0.8,sarsa_lambda_0.9,sarsa_lambda_0.95,td_conj_hs,td_conj_fr,td_conj_pr,td_conj_hs_paper,td_conj_fr_paper,td_conj_pr_paper
      algo.trace: accumulating,dutch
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
  callbacks:
    preflight:
      _target_: torch_homing.trainers.launch.Preflight
    final:
      _target_: torch_homing.trainers.final.FinalCheck
  output_subdir: ${resume_hydra_subdir:${resume},${hydra.runtime.output_dir}}
  overrides:
    hydra:
    - hydra.sweep.dir=/work/exp4/outputs/final/acrobot
    - hydra.mode=MULTIRUN
    task:
    - +study_algo=sarsa_lambda_0.4
    - algo.trace=dutch
    - +experiment=final
    - env=acrobot
    - final.best=/work/exp4/outputs/param_study/acrobot/report/study_best.csv
    - checkpoint_every=5
    - resume=auto
  job:
    name: train
    chdir: false
    override_dirname: +experiment=final,+study_algo=sarsa_lambda_0.4,algo.trace=dutch,checkpoint_every=5,env=acrobot,final.best=/work/exp4/outputs/param_study/acrobot/report/study_best.csv,resume=auto
    id: train_3
    num: 3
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
    cwd: /work/exp4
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
    output_dir: /work/exp4/outputs/final/acrobot/sarsa_lambda_0.4_dutch
    choices:
      experiment: final
      study_algo: sarsa_lambda_0.4
      preset: default
      env: acrobot
      tuning: none
      logger: csv
      algo: sarsa_lambda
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
