# DRL environment (paper Section IV.B). Schema and meaning of every key: ris_thz/envs/config.py (EnvConfig).
episode_steps: 200          # T (paper Table I: 20000)
action_mode: auto           # auto (the agent preset decides: ddpg -> phases, ddpg_paper -> full) | full (F and Phi_i, D_a = 2MK + 2 sum N_i) | phases (Phi_i only)
phases_precoder: auto       # auto (zf_wf if K <= M else rzf) | zf_wf | zf | rzf | mrt | wmmse | method1 | method2   (phases mode only)
init: random                # random | method1 (needs K <= M) | method2   (initial action at reset, IV.C)
reward_penalty: 0.0         # lambda of the beam-direction change penalty (IV.B.3)
channel_process: static     # static (fixed within an episode) | gauss_markov
correlation: 0.99           # rho of gauss_markov
observation: full           # full (paper's state + direct channel) | cascaded (per-hop factors, O(N(K+M)))
normalization: observation_norm  # observation_norm (seeded loc/scale) | vecnorm (VecNormV2) | none
norm_samples: 1024
norm_seed: null             # null -> seed + 7919
norm_stats_path: null       # .pt file: loaded if present, written after estimation otherwise
vecnorm_decay: 0.999
layout: blocks              # blocks ([Re, Im] ports, paper) | interleaved
residual: false             # action = correction of the previous action
residual_scale: 0.1
keep_state: false           # keep raw ("channels", "prev_action") entries in the transformed output
check_actions: true         # ValueError on NaN/inf actions
fused_features: true       # one-pass observation builder (false: ComplexSplit -> CatTensors -> ObservationNorm)
dtype: float32
reward_baseline: none        # none (r = C) | theta_one (r = C - C(theta = 1, closed-form F): advantage over theta = 1)
observe_prev_action: true    # F^(t-1), Phi^(t-1) in the state (paper); false: channel-only state (bandit, gamma = 0)
wideband_observation: center  # subcarriers > 1 only: center (s = S // 2) | edges (first, centre, last) | all
