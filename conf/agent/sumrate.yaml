# Critic-free learner on the exact sum rate (see ris_thz.agents.config.SumRateConfig): the policy outputs the
# RIS phases, the precoder is computed in closed form / by unrolled WMMSE inside the differentiable objective.
defaults:
  - sumrate_schema
  - /network@_global_.network: gnn   # the agent's network preset (network=<preset> replaces it)
  - _self_

name: sumrate
algorithm: sumrate
lr: ${lr}
lr_decay_mode: cosine
lr_decay: 0.0
min_lr: 1.0e-5
grad_clip: 1.0
precoder: env           # F inside the loss = the env's phases_precoder (wmmse3 below: cheap and differentiable)
eval_precoder: wmmse10  # F for the policy's phases at held-out evaluation (null: the training one); same phases,
                        # a better precoder: I=1 K=4 3 m 0.887 -> 0.938 of AO at ~1 ms/ch more (docs/results.md)
env_overrides:
  action_mode: phases
  phases_precoder: wmmse3   # 3 unrolled WMMSE steps from RZF: differentiable, good at low SNR
