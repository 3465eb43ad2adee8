# The paper's Table I: Z = 5000 episodes of T = 20000 steps (a GPU / cluster job).
name: paper
episodes: 5000
episode_steps: 20000
init_random_frames: 10000
eval_channels: 256
eval_refine_steps: 20000
checkpoint_interval: 100000
