# metrics.csv only (always written, whatever the backend).
backend: csv
project: ris_thz
mode: offline
log_interval: 100
