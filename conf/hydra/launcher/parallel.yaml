# Local parallel multirun with joblib (hydra-joblib-launcher, the `launchers` extra):
#   python -m ris_thz.train -m hydra/launcher=parallel hop=1,2 users=4,32 budget=smoke
# One process per job; keep n_jobs x torch threads <= CPU cores.
defaults:
  - joblib
n_jobs: 2
