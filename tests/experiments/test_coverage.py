"""Coverage range at a throughput threshold: exact crossings, censoring, interpolation, bootstrap, gains."""

import math

import pytest
import torch

from ris_thz.experiments.coverage import (
    ABOVE, CROSSES, NEVER, coverage_range, estimate_ranges, range_gain,
)

D = [1.0, 2.0, 4.0, 8.0]


def test_interpolates_linearly_between_samples():
    r, s = coverage_range(D, torch.tensor([4.0, 3.0, 2.0, 0.0]), 1.0)
    assert int(s) == CROSSES
    assert float(r) == pytest.approx(4.0 + 0.5 * 4.0)  # 2 -> 0 between 4 m and 8 m crosses 1 halfway


def test_exact_crossing_at_a_sample_is_that_distance():
    r, s = coverage_range(D, torch.tensor([3.0, 1.0, 0.5, 0.1]), 1.0)
    assert int(s) == CROSSES and float(r) == pytest.approx(2.0)


def test_never_reaching_and_always_above_are_flagged():
    r, s = coverage_range(D, torch.tensor([[0.9, 0.5, 0.2, 0.1], [5.0, 4.0, 3.0, 2.0]]), 1.0)
    assert s.tolist() == [NEVER, ABOVE]
    assert math.isnan(float(r[0]))
    assert float(r[1]) == 8.0  # a lower bound: the largest sampled distance


def test_last_crossing_counts_for_non_monotone_curves():
    r, s = coverage_range(D, torch.tensor([0.5, 2.0, 0.5, 0.1]), 1.0)  # dips below, recovers, falls again
    assert int(s) == CROSSES and float(r) == pytest.approx(2.0 + (1.0 / 1.5) * 2.0)


def test_batched_over_leading_dims_and_bad_input():
    v = torch.rand(3, 5, 4)
    r, s = coverage_range(D, v, 0.5)
    assert r.shape == s.shape == (3, 5)
    with pytest.raises(ValueError, match="increasing"):
        coverage_range([1.0, 1.0, 2.0, 3.0], v, 0.5)
    with pytest.raises(ValueError, match="last dimension"):
        coverage_range([1.0, 2.0], v, 0.5)


def test_bootstrap_ci_brackets_the_point_and_is_seeded():
    gen = torch.Generator().manual_seed(0)
    x = torch.tensor([4.0, 3.0, 2.0, 0.0]) + 0.3 * torch.randn(64, 4, generator=gen)
    a = estimate_ranges(D, x.unsqueeze(0), 1.0, num_resamples=200, seed=1)[0]
    b = estimate_ranges(D, x.unsqueeze(0), 1.0, num_resamples=200, seed=1)[0]
    assert a == b
    assert a.status == CROSSES and a.ci_low <= a.range_m <= a.ci_high
    assert "m [" in a.describe(1.0, 8.0)


def test_range_gain_exact_bound_and_undefined():
    base = torch.tensor([4.0, 3.0, 2.0, 0.0]).expand(16, 4)  # range 6 m
    better = torch.tensor([4.0, 4.0, 4.0, 0.5]).expand(16, 4)  # range 4 + (3/3.5)*4 m
    g = range_gain(D, better, base, 1.0, num_resamples=50)
    assert g["kind"] == "exact"
    assert g["gain"] == pytest.approx((4.0 + 4.0 * 3.0 / 3.5) / 6.0 - 1.0)
    above = torch.full((16, 4), 5.0)
    assert range_gain(D, above, base, 1.0, num_resamples=50)["kind"] == "lower_bound"
    assert range_gain(D, above, above, 1.0, num_resamples=50)["kind"] == "undefined"
    never = torch.full((16, 4), 0.1)
    assert "never" in range_gain(D, base, never, 1.0, num_resamples=50)["describe"]
