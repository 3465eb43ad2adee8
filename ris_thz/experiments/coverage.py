"""Coverage range: the largest transmission distance at which a throughput curve still reaches a threshold.

The paper's headline claim ("+50 % coverage range at 1 Gbps") is a statement about where the throughput-vs-
distance curves cross 1 Gbps. Here that is made exact and testable:

* the range of a sampled curve ``v(d_0 < d_1 < ... < d_{D-1})`` is the largest ``d`` with ``v(d) >= threshold``
  under linear interpolation between samples, i.e. with ``i`` the *last* sample at or above the threshold,
  ``d_i + (v_i - thr) / (v_i - v_{i+1}) * (d_{i+1} - d_i)``;
* two cases have no crossing inside the sampled interval and are flagged, never silently clipped:
  ``NEVER`` -- every sample is below the threshold (range ``< d_0``, value ``nan``), and
  ``ABOVE`` -- the curve is still at or above the threshold at the largest distance (range ``>= d_{D-1}``,
  value ``d_{D-1}`` as a lower bound);
* the uncertainty comes from a seeded bootstrap over channel realisations: resample the channels with
  replacement, recompute the mean curve and its range. Curves evaluated on the same channel set (every scheme of
  one panel) are resampled *paired*, so range gains get a paired CI as well.

Everything is batched torch: ``values`` may carry any leading batch shape (bootstrap replicates, curves).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

CROSSES, NEVER, ABOVE = 0, 1, 2
STATUS_NAMES = {CROSSES: "crosses", NEVER: "never reaches", ABOVE: "above at the largest distance"}


def coverage_range(distances, values, threshold: float = 1.0) -> tuple[torch.Tensor, torch.Tensor]:
    """Largest distance with ``values >= threshold`` (linear interpolation between samples).

    Args:
        distances: [D] strictly increasing sample distances in m.
        values: [..., D] curve values (e.g. mean throughput in Gbps) at those distances.
        threshold: the level to cross, in the unit of ``values``.

    Returns:
        ``(range_m, status)``, both of shape ``values.shape[:-1]``: ``range_m`` float64 (``nan`` where the
        status is ``NEVER``, ``distances[-1]`` -- a lower bound -- where it is ``ABOVE``) and ``status`` int64
        with the codes ``CROSSES``, ``NEVER``, ``ABOVE``.
    """
    d = torch.as_tensor(distances, dtype=torch.float64)
    v = torch.as_tensor(values, dtype=torch.float64)
    if d.ndim != 1 or d.numel() < 1:
        raise ValueError(f"distances: expected a non-empty 1-D sequence, got shape {tuple(d.shape)}")
    if v.shape[-1:] != d.shape:
        raise ValueError(f"values: last dimension must match distances ({d.numel()}), got shape {tuple(v.shape)}")
    if d.numel() > 1 and not bool((d[1:] > d[:-1]).all()):
        raise ValueError(f"distances: must be strictly increasing, got {d.tolist()}")
    if torch.isnan(v).any():
        raise ValueError("values: contain NaN; every curve needs a value at every distance")
    D = d.numel()
    above = v >= threshold
    idx = torch.arange(D).expand_as(v)
    last = torch.where(above, idx, torch.full_like(idx, -1)).amax(dim=-1)  # last sample at/above, -1 if none
    status = torch.full(last.shape, CROSSES, dtype=torch.int64)
    status[last < 0] = NEVER
    status[last == D - 1] = ABOVE
    i = last.clamp(0, max(D - 2, 0))
    j = (i + 1).clamp(max=D - 1)
    vi = v.gather(-1, i.unsqueeze(-1)).squeeze(-1)
    vj = v.gather(-1, j.unsqueeze(-1)).squeeze(-1)
    frac = ((vi - threshold) / (vi - vj).clamp_min(1e-300)).clamp(0.0, 1.0)  # vi >= thr > vj where CROSSES
    rng = d[i] + frac * (d[j] - d[i])
    rng = torch.where(status == ABOVE, d[-1].expand_as(rng), rng)
    rng = torch.where(status == NEVER, torch.full_like(rng, math.nan), rng)
    return rng, status


@dataclass
class RangeEstimate:
    """Coverage range of one curve: point estimate on the full channel set + bootstrap percentile CI."""

    range_m: float  # nan when status is NEVER; a lower bound (= d_max) when ABOVE
    status: int
    ci_low: float  # 2.5 % / 97.5 % bootstrap percentiles of the range (NEVER replicates count as 0 m)
    ci_high: float
    frac_censored: float  # share of bootstrap replicates that are NEVER or ABOVE

    def describe(self, d_min: float, d_max: float) -> str:
        """Human form: ``12.3 m [11.0, 13.5]``, ``>= 20 m`` or ``never (< 1 m)``."""
        if self.status == NEVER:
            return f"never (< {d_min:g} m)"
        if self.status == ABOVE:
            return f">= {d_max:g} m"
        return f"{self.range_m:.1f} m [{self.ci_low:.1f}, {self.ci_high:.1f}]"


def bootstrap_indices(num_channels: int, num_resamples: int, seed: int) -> torch.Tensor:
    """[R, n] channel indices drawn with replacement from a seeded generator (the same for every curve)."""
    gen = torch.Generator().manual_seed(int(seed))
    return torch.randint(num_channels, (num_resamples, num_channels), generator=gen)


def bootstrap_ranges(
    distances, per_channel, threshold: float = 1.0, num_resamples: int = 1000, seed: int = 0
) -> tuple[torch.Tensor, torch.Tensor]:
    """Ranges of bootstrap mean curves.

    Args:
        per_channel: [C, n, D] values of C curves on n channels (channel b is the same realisation for every
            curve, so the resampling is paired) at D distances.

    Returns:
        ``(range_m [C, R], status [C, R])`` from :func:`coverage_range` of each resampled mean curve.
    """
    x = torch.as_tensor(per_channel, dtype=torch.float64)
    if x.ndim != 3:
        raise ValueError(f"per_channel: expected [curves, channels, distances], got shape {tuple(x.shape)}")
    idx = bootstrap_indices(x.shape[1], num_resamples, seed)  # [R, n]
    means = x[:, idx, :].mean(dim=2)  # [C, R, D]
    return coverage_range(distances, means, threshold)


def estimate_ranges(
    distances, per_channel, threshold: float = 1.0, num_resamples: int = 1000, seed: int = 0
) -> list[RangeEstimate]:
    """Point estimate (mean curve over all channels) and bootstrap CI for each of C curves ([C, n, D])."""
    x = torch.as_tensor(per_channel, dtype=torch.float64)
    point, status = coverage_range(distances, x.mean(dim=1), threshold)
    boot, boot_status = bootstrap_ranges(distances, x, threshold, num_resamples, seed)
    boot = torch.where(boot_status == NEVER, torch.zeros_like(boot), boot)
    lo = torch.quantile(boot, 0.025, dim=-1)
    hi = torch.quantile(boot, 0.975, dim=-1)
    censored = (boot_status != CROSSES).double().mean(dim=-1)
    return [
        RangeEstimate(float(point[c]), int(status[c]), float(lo[c]), float(hi[c]), float(censored[c]))
        for c in range(x.shape[0])
    ]


def range_gain(
    distances, per_channel_a, per_channel_b, threshold: float = 1.0, num_resamples: int = 1000, seed: int = 0
) -> dict:
    """Relative range gain of curve a over curve b, ``range_a / range_b - 1``, with a paired bootstrap CI.

    ``per_channel_a`` and ``per_channel_b`` are [n, D] on the same channels. The result says whether the
    estimate is exact (both cross), a lower bound (a is still above at d_max), an upper bound (b is), or
    undefined (b never reaches the threshold, or both are censored the same way).

    Returns:
        dict with ``gain`` (fraction, nan when undefined), ``ci_low``, ``ci_high``, ``kind`` in
        {"exact", "lower_bound", "upper_bound", "undefined"} and a text ``describe`` such as ``+48 % [31, 66]``.
    """
    x = torch.stack([torch.as_tensor(per_channel_a), torch.as_tensor(per_channel_b)]).double()
    (ra, rb), (sa, sb) = coverage_range(distances, x.mean(dim=1), threshold)
    boot, _ = bootstrap_ranges(distances, x, threshold, num_resamples, seed)
    sa, sb = int(sa), int(sb)
    if sb == NEVER or sa == NEVER or (sa == ABOVE and sb == ABOVE):
        kind = "undefined"
    elif sa == ABOVE:
        kind = "lower_bound"
    elif sb == ABOVE:
        kind = "upper_bound"
    else:
        kind = "exact"
    gain = float(ra / rb - 1.0) if kind != "undefined" else math.nan
    ratios = boot[0] / boot[1] - 1.0
    ratios = ratios[torch.isfinite(ratios)]
    lo, hi = (float(torch.quantile(ratios, 0.025)), float(torch.quantile(ratios, 0.975))) if ratios.numel() else (
        math.nan, math.nan)
    if kind == "undefined":
        why = "baseline never reaches the threshold" if sb == NEVER else (
            "curve never reaches the threshold" if sa == NEVER else "both above at the largest distance")
        text = f"n/a ({why})"
    else:
        sign = {"exact": "", "lower_bound": ">= ", "upper_bound": "<= "}[kind]
        text = f"{sign}{100 * gain:+.0f} % [{100 * lo:+.0f}, {100 * hi:+.0f}]"
    return {"gain": gain, "ci_low": lo, "ci_high": hi, "kind": kind, "describe": text}
