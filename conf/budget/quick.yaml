# A few minutes on 2 CPU cores.
name: quick
episodes: 20
episode_steps: 200
init_random_frames: 1000
eval_channels: 64
eval_refine_steps: 200
eval_seed_offset: 10000
checkpoint_interval: 1000
max_seconds: 240     # training stops after 4 min (then evaluates): the headline command stays near 5 min
num_threads: 0       # torch CPU threads (0 = torch default: all cores; tests use 1)
eval_polish_iters: 10   # k ao / rcg iterations from the policy's single action vs from a random start (0 = off)
eval_polish_solver: ao
