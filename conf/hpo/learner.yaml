# @package _global_
# Optuna search over the sumrate learner's knobs (the hpo extra: pip install 'ris_thz[hpo]'), one training job
# per trial, maximising the returned objective (objective=ratio: held-out single action / best classical scheme):
#   python -m ris_thz.train -m +hpo=learner hydra.sweeper.n_trials=8 budget=smoke
# Resume a killed search: the same command with hydra.sweep.dir=<its sweep dir> (the study is <sweep dir>/optuna.db).
# A key=value on the command line fixes that key; key=choice(...) / key=interval(a,b) replaces its range.
defaults:
  - override /hydra/sweeper: optuna

hydra:
  sweeper:
    direction: maximize
    study_name: learner
    storage: sqlite:///${hydra.sweep.dir}/optuna.db
    n_trials: 20          # the search's total; a resumed search runs only the missing ones
    n_jobs: 1             # trials launched together (parallel launchers: joblib, ray, slurm)
    max_failure_rate: 1.0 # a failed job is a failed trial; the search goes on
    sampler:             # TPE (the optuna sweeper's default sampler)
      seed: ${seed}       # a resumed search continues with seed + trials so far
      n_startup_trials: 5 # random trials before TPE models the results
    params:
      lr: tag(log, interval(1e-4, 1e-2))                        # mu_a (default 1e-3)
      network.hidden: choice(32, 64, 128, 256)                  # width of every GNN layer (128)
      network.layers: choice(1, 2, 3)                           # message-passing layers (2)
      network.refine_steps: int(interval(1, 6))                 # unrolled alignment steps (3; >= 1 with user_chains)
      num_envs: choice(16, 32, 64, 128)                         # channels per update (null: 64 at K = 4)
      agent.env_overrides.phases_precoder: choice(wmmse1, wmmse2, wmmse3, wmmse5)  # unrolled WMMSE steps of F (wmmse3)
  callbacks:
    hpo:  # resume (n_trials = the total, job n = trial n) and hpo_report.md (ris_thz/hpo.py)
      _target_: ris_thz.hpo.OptunaStudy
