# Seconds: for tests and CI.
name: smoke
episodes: 2
episode_steps: 20
init_random_frames: 64
eval_channels: 8
eval_refine_steps: 10
checkpoint_interval: 20
