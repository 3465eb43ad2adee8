"""The learners benchmark's bookkeeping: evaluations until a target, and the online summary row."""

from __future__ import annotations

import math

import torch

from benchmarks.bench_learners import evaluations_to_target, online_stats


def test_evaluations_to_target_counts_the_first_evaluation_whose_best_reaches_it():
    curve = torch.tensor([[0.1, 1.0, 0.2], [0.9, 0.5, 0.3], [0.2, 0.1, 0.4]])  # [T = 3, B = 3]
    target = torch.tensor([0.8, 0.95, 0.5])
    evals = evaluations_to_target(curve, target)
    # channel 0 reaches 0.8 at evaluation 2, channel 1 at evaluation 1, channel 2 never (best 0.4 < 0.5)
    assert evals[:2].tolist() == [2.0, 1.0] and math.isinf(float(evals[2]))
    row = online_stats("x", evals, curve.max(0).values, torch.ones(3), budget=3)
    assert abs(row["reached_frac"] - 2 / 3) < 1e-12 and row["median_evals"] == 2.0
    assert abs(row["best_to_ao"] - (0.9 + 1.0 + 0.4) / 3) < 1e-6
