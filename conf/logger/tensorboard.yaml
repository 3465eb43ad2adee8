# metrics.csv + TensorBoard event files in <run dir>/tensorboard; `make dashboard` serves runs/.
backend: tensorboard
project: ris_thz
mode: offline
log_interval: 100
