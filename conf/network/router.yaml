# The learned router (ris_thz.agents.router) for scenario.kind=network: a graph network over users and RISs,
# closed-form route candidates scored per RIS, unrolled phase ascent and WMMSE on the exact network sum rate.
# The default network of agent=sumrate on a network scenario (python -m ris_thz.train scenario=paper_network).
defaults:
  - router_schema
  - _self_

name: router
kind: router
hidden: 64
layers: 3
ascent_steps: 4
ascent_step: 0.3
cophase: true
precoder_steps: 10
eval_precoder_steps: 100
