# metrics.csv + Weights & Biases. Offline by default (files under runs/wandb, `wandb sync` uploads later);
# logger.mode=online needs an account, logger.mode=disabled makes it a no-op.
backend: wandb
project: ris_thz
mode: offline
log_interval: 100
