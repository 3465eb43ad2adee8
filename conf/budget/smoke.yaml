# Seconds: for tests and CI.
name: smoke
episodes: 2
episode_steps: 20
init_random_frames: 64
eval_channels: 8
eval_refine_steps: 10
eval_seed_offset: 10000
checkpoint_interval: 20
max_seconds: null
num_threads: 1       # torch CPU threads (0 = torch default)
eval_polish_iters: 10   # k ao / rcg iterations from the policy's single action vs from a random start (0 = off)
eval_polish_solver: ao
