# The paper's Table I: Z = 5000 episodes of T = 20000 steps (a GPU / cluster job).
name: paper
episodes: 5000
episode_steps: 20000
init_random_frames: 10000
eval_channels: 256
eval_refine_steps: 20000
eval_seed_offset: 10000
checkpoint_interval: 100000
max_seconds: null
num_threads: 0       # torch CPU threads (0 = torch default: all cores; tests use 1)
eval_polish_iters: 10   # k ao / rcg iterations from the policy's single action vs from a random start (0 = off)
eval_polish_solver: ao
