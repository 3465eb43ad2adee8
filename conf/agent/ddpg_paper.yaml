# The paper's recipe (Table I, Algorithm 1) on top of conf/agent/ddpg.yaml, listing only what it changes: full
# action (F and every Phi_i, D_a = 2MK + 2 sum N_i), beta = 0.99, W = 16, tau = 1e-3 and the paper's exploration;
# one update and one soft target update (U = 1) per env step, mu <- (1 - lambda) mu per episode (lambda = 0.005,
# see AgentConfig.lr_decay_mode), D = 100000, as in ddpg.yaml.
defaults:
  - ddpg
  - _self_

name: ddpg_paper
gamma: 0.99          # beta
tau: 1.0e-3          # tau_a = tau_c
batch_size: 16       # W
exploration_sigma_init: 0.2
exploration_sigma_end: 0.01
exploration_annealing_frames: 100000
env_overrides:
  action_mode: full  # (ddpg.yaml's phases_precoder: auto stays: the full action carries F itself)
