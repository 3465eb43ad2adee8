# python -m ris_thz.figures [only=[fig_lr,fig_power]] [scale=quick|paper|smoke] [replot=DIR] [estimate=true|counts] [jobs=N]
#        [train overrides]
# The paper's six figures (PNG + CSV + resolved configs + REPORT.md) into runs/figures/<date>/.
# One figure = +experiment=<name> (conf/experiment/fig_*.yaml) on top of this file; schema:
# ris_thz/experiments/config.py (FiguresConfig extends TrainConfig, so every training key works here).
defaults:
  - figures_schema
  - scenario: paper          # literal reading of the paper; scenario=paper_aperture is the physical alternative
  - env: default
  - agent: ddpg
  - budget: quick            # replaced by budget=<scale> unless given on the command line
  - logger: csv
  - override hydra/help: figures  # --help: the preset groups and the short keys (make docs writes it)
  - _self_
  - override network: paper   # the agent preset brings network=small; the figures use the paper's networks

# The short keys (hop, users, ..., seed, device) and their defaults: ris_thz.config.PaperKnobs, as for train.
mode: online      # DRL runs learn on the evaluation channel set itself (ris_thz.train docstring)
num_envs: null    # B: null -> 64 (heldout) or budget.eval_channels (online: env b serves channel b)
eval_schemes: []  # the figures solve the classical schemes themselves, on the same channels

only: []          # figure names; empty = all six
scale: quick
replot: null
out_dir: null     # default runs/figures/<date>
scenario_plots: true
jobs: 0            # worker processes, one figure each (one torch thread each); 1 = one after another here; 0 = one per core
estimate: false    # true: the wall-time estimate of this run (measured unit costs), nothing run; counts: work counts only
# Applied to every figure before its own figure.scales entry and the command line (which win).
# quick: small actor/critic (64x64) and short runs so that all six figures fit in ~10 min on 2 CPU cores;
# paper: the paper's networks (conf/network/paper.yaml) and budget (conf/budget/paper.yaml).
scale_overrides:
  smoke: ["network.actor_hidden=[32,32]", "network.critic_hidden=[32,32]", env.norm_samples=32,
          budget.episodes=1, budget.episode_steps=12, budget.init_random_frames=16]
  quick: ["network.actor_hidden=[64,64]", "network.critic_hidden=[64,64]", env.norm_samples=64,
          budget.episodes=1, budget.episode_steps=40, budget.init_random_frames=160,
          "++figure.solver_options.ao.patience=3"]  # AO stops after 3 flat iterations (3.5x faster, -0.4 %; paper: the converged 10)
  paper: []

logger:
  log_interval: 1 # one metrics row per env step (the reward curves)

hydra:
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [out_dir, device, only, replot, estimate, jobs]
  run:
    dir: runs/figures/${now:%Y-%m-%d}
  sweep:
    dir: runs/multirun/figures/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${hydra.job.num}${prefix_nonempty:${hydra.job.override_dirname}}  # <n>_<overrides>, long lists cut + hashed
