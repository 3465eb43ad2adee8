"""REPORT claims of fig_comparison, fig_power, fig_cdf and fig_lr on synthetic rows with a known verdict.

Every claim is checked in both directions (a data set where the paper's claim holds and one where it fails), with
the exact verdict string and the numbers we constructed in the ``ours`` text, so that an assessor that inverts
its logic (or swaps curves, sorts power labels as strings, counts a reference curve as a benchmark...) fails.
Curve and panel labels are the ones conf/experiment/fig_*.yaml produce; the row fields are the CSV fields of
ris_thz.experiments.runner.CSV_FIELDS for each figure kind.
"""

import math

import pytest

from ris_thz.experiments.report import (
    FAILS, HOLDS, PARTLY, UNTESTABLE, assess_cdf, assess_comparison, assess_lr, assess_power, magnitude_verdict,
    ordering_verdict,
)
from ris_thz.experiments.runner import CSV_FIELDS

META = {"figure": {"threshold_gbps": 1.0, "bootstrap": 20}, "budget": {"episodes": 1, "episode_steps": 40}}

# fig_comparison's quick-scale grids: classical curves at `distances`, DRL curves at `drl_distances` only
CLASSICAL_D = [1.0, 2.5, 5.0, 10.0, 15.0, 20.0]
DRL_D = [1.0, 10.0, 20.0]
K4 = "K=4 (feasible variant), scenario=paper"
K32 = "K=32 (stated setting), scenario=paper_aperture"
METHODS = {"ZF without RIS": "zf", "RZF without RIS (ZF infeasible for K>M)": "rzf",
           "WMMSE without RIS (reference)": "wmmse", "AO, single hop": "ao", "DRL, single hop": "drl",
           "DRL, two hops": "drl", "AO, two hops (reference)": "ao"}


def by_claim(claims: list[dict]) -> dict[str, dict]:
    """claim text (without the "[panel] " prefix) -> claim; asserts no claim text repeats."""
    out = {c["claim"].split("] ", 1)[1]: c for c in claims}
    assert len(out) == len(claims)
    return out


# ---- fig_comparison (kind distance, results.csv rows) ---------------------------------------------------
def polyline(v1: float, v10: float, v20: float, d: float) -> float:
    """Piecewise linear through (1, v1), (10, v10), (20, v20): the same crossing on either distance grid."""
    if d <= 10.0:
        return v1 + (v10 - v1) * (d - 1.0) / 9.0
    return v10 + (v20 - v10) * (d - 10.0) / 10.0


def distance_rows(panel: str, curves: dict[str, tuple[float, float, float]]) -> list[dict]:
    """results.csv rows: throughput = the polyline at each distance on 4 channels (+-1 %, mean exact)."""
    out = []
    for curve, anchors in curves.items():
        method = METHODS[curve]
        for d in DRL_D if method == "drl" else CLASSICAL_D:
            for ch in range(4):
                v = polyline(*anchors, d) * (1.0 + 0.01 * (ch - 1.5))
                out.append({"panel": panel, "curve": curve, "method": method, "distance_m": d, "channel": ch,
                            "sum_rate": v, "throughput_gbps": v, "solve_time_ms": 1.0})
    assert set(out[0]) == set(CSV_FIELDS["distance"])
    return out


# Two-hop DRL ahead of everything, its lead growing with d. Ranges at 1 Gbps (crossing between 10 and 20 m):
# two hops 10 + 0.5/0.6*10 = 18.33 m, ZF 10 + 0.1/1.0*10 = 11 m (+67 %), single hop 10 + 0.45/0.75*10 = 16 m
# (+15 %). AO/DRL single hop 5.05/5, 1.48/1.45, 0.84/0.7 -> mean 1.077. The AO two-hop reference is above the
# DRL two-hop curve everywhere: it is no benchmark ("reference"), counting it would give 9/12 -> partly.
COMPARISON_HOLDS = {
    "ZF without RIS": (5.0, 1.1, 0.1),
    "AO, single hop": (5.05, 1.48, 0.84),
    "DRL, single hop": (5.0, 1.45, 0.7),
    "DRL, two hops": (5.1, 1.5, 0.9),
    "AO, two hops (reference)": (6.0, 2.0, 1.2),
}
# The reverse: two-hop DRL is the worst curve (range 11 m vs 18.33 m RZF: -40 %, vs 16 m single hop: -31 %),
# its deficit grows with d, AO single hop below DRL single hop (mean ratio 0.860), two hops beats a benchmark
# in 1 of 9 (benchmark, distance) pairs (AO single hop at 1 m). The WMMSE reference is not a benchmark.
COMPARISON_FAILS = {
    "RZF without RIS (ZF infeasible for K>M)": (5.1, 1.5, 0.9),
    "WMMSE without RIS (reference)": (1.0, 0.5, 0.05),
    "AO, single hop": (4.9, 1.3, 0.5),
    "DRL, single hop": (5.05, 1.45, 0.7),
    "DRL, two hops": (5.0, 1.1, 0.1),
    "AO, two hops (reference)": (4.0, 1.0, 0.2),
}
GAP = "the gap (two-hop DRL minus no-RIS baseline) grows with distance"
AO_VS_DRL = "AO single hop is a little better than DRL single hop"
BEST = "two-hop DRL nearly always gives the best throughput"
VS_BASE = "two-hop DRL ~ +50 % coverage range vs ZF without RIS at 1 Gbps"
VS_ONE = "two-hop DRL ~ +14 % coverage range vs single hop at 1 Gbps"


def test_comparison_claims_hold():
    claims = assess_comparison(META, distance_rows(K4, COMPARISON_HOLDS))
    assert [c["claim"].split("] ")[0] for c in claims] == [f"[{K4}"] * 5
    c = by_claim(claims)
    assert c[VS_BASE]["verdict"] == HOLDS
    assert c[VS_BASE]["ours"].startswith("DRL, two hops vs ZF without RIS: +67 % [")
    assert c[VS_ONE]["verdict"] == HOLDS
    assert c[VS_ONE]["ours"].startswith("DRL, two hops vs DRL, single hop: +15 % [")
    assert c[GAP]["verdict"] == HOLDS
    assert c[GAP]["ours"] == "gap [Gbps] at d=1, 10, 20: +0.1, +0.4, +0.8; ratio 1.02, 1.36, 9"
    assert c[AO_VS_DRL]["verdict"] == HOLDS
    assert c[AO_VS_DRL]["ours"].startswith("mean AO/DRL throughput ratio 1.077 over d=[1.0, 10.0, 20.0]")
    assert c[BEST]["verdict"] == HOLDS
    assert c[BEST]["ours"] == "best (>= each benchmark) in 9/9 (benchmark, distance) pairs"


def test_comparison_claims_fail():
    claims = assess_comparison(META, distance_rows(K32, COMPARISON_FAILS))
    c = by_claim(claims)
    assert len(c) == 5
    assert c[VS_BASE]["verdict"] == FAILS
    assert c[VS_BASE]["ours"].startswith("DRL, two hops vs RZF without RIS (ZF infeasible for K>M): -40 % [")
    assert c[VS_ONE]["verdict"] == FAILS
    assert c[VS_ONE]["ours"].startswith("DRL, two hops vs DRL, single hop: -31 % [")
    assert c[GAP]["verdict"] == FAILS
    assert c[GAP]["ours"] == "gap [Gbps] at d=1, 10, 20: -0.1, -0.4, -0.8; ratio 0.98, 0.733, 0.111"
    assert c[AO_VS_DRL]["verdict"] == FAILS
    assert c[AO_VS_DRL]["ours"].startswith("mean AO/DRL throughput ratio 0.860 over")
    assert c[BEST]["verdict"] == FAILS
    assert c[BEST]["ours"] == "best (>= each benchmark) in 1/9 (benchmark, distance) pairs"


def test_comparison_panels_are_judged_separately_and_gap_needs_a_real_lead():
    rows = distance_rows(K4, COMPARISON_HOLDS) + distance_rows(K32, COMPARISON_FAILS)
    claims = assess_comparison(META, rows)
    assert len(claims) == 10
    assert [c["verdict"] for c in claims] == [HOLDS] * 5 + [FAILS] * 5
    assert all(c["claim"].startswith(f"[{K4}]") for c in claims[:5])
    assert all(c["claim"].startswith(f"[{K32}]") for c in claims[5:])
    # the gap grows in Gbps and as a ratio, but two hops is < 5 % ahead at 20 m: no gap to speak of
    small = dict(COMPARISON_HOLDS, **{"ZF without RIS": (5.0, 1.1, 0.1), "DRL, two hops": (5.0, 1.1002, 0.104)})
    assert by_claim(assess_comparison(META, distance_rows(K4, small)))[GAP]["verdict"] == FAILS
    # AO single hop far (> 20 %) above DRL single hop: same direction, "partly"
    far = dict(COMPARISON_HOLDS, **{"DRL, single hop": (2.5, 0.725, 0.35)})
    assert by_claim(assess_comparison(META, distance_rows(K4, far)))[AO_VS_DRL]["verdict"] == PARTLY


# ---- steps figures (curves.csv rows) ----------------------------------------------------------------
STEPS = list(range(1, 41))


def steps_rows(panel: str, curves: dict[str, tuple[float, int]], seeds=(0, 1)) -> list[dict]:
    """curves.csv rows: average reward = final/2 before step ``conv``, ``final`` from then on (seed mean exact:
    seeds are offset by -+1 %), so the running average is within 5 % of its final value from step ``conv``."""
    out = []
    for curve, (final, conv) in curves.items():
        for i, seed in enumerate(seeds):
            scale = 1.0 + 0.01 * (2 * i - (len(seeds) - 1))
            for t in STEPS:
                avg = (final if t >= conv else 0.5 * final) * scale
                out.append({"panel": panel, "curve": curve, "seed": seed, "step": t, "reward": avg + 0.1 * (-1) ** t,
                            "average_reward": avg})
    assert set(out[0]) == set(CSV_FIELDS["steps"])
    return out


P = "scenario=paper"
INCREASE = "instant and average rewards increase with P_t"
FASTER = "converges faster at low power (P_t=5 W) than at high power (P_t=30 W)"


def test_power_claims_hold():
    # rows in a non-sorted order: 30 W first, and "20" < "30" < "5" as strings -- P_t must be sorted as numbers
    rows = steps_rows(P, {"P_t=30 W": (5.0, 30), "P_t=5 W": (2.0, 5), "P_t=20 W": (4.0, 10)})
    c = by_claim(assess_power(META, rows))
    assert c[INCREASE]["verdict"] == HOLDS
    assert c[INCREASE]["ours"] == ("P_t=5 W: 2.000, P_t=20 W: 4.000, P_t=30 W: 5.000 bit/s/Hz "
                                   "(final average reward)")
    assert c[FASTER]["verdict"] == HOLDS
    assert c[FASTER]["ours"].startswith("P_t=5 W: step 5, P_t=20 W: step 10, P_t=30 W: step 30 ")


def test_power_claims_fail():
    rows = steps_rows(P, {"P_t=5 W": (5.0, 30), "P_t=20 W": (4.0, 10), "P_t=30 W": (2.0, 5)})
    c = by_claim(assess_power(META, rows))
    assert c[INCREASE]["verdict"] == FAILS
    assert c[INCREASE]["ours"].startswith("P_t=5 W: 5.000, P_t=20 W: 4.000, P_t=30 W: 2.000 ")
    assert c[FASTER]["verdict"] == FAILS
    assert c[FASTER]["ours"].startswith("P_t=5 W: step 30, P_t=20 W: step 10, P_t=30 W: step 5 ")
    # one of the two neighbouring pairs in order is not "most": still does not hold; equal convergence neither
    rows = steps_rows(P, {"P_t=5 W": (2.0, 10), "P_t=20 W": (5.0, 10), "P_t=30 W": (4.0, 10)})
    c = by_claim(assess_power(META, rows))
    assert c[INCREASE]["verdict"] == FAILS
    assert c[FASTER]["verdict"] == FAILS


LR_BEST = "lr = 1e-3 gives the best average reward; 1e-2 and 1e-5 are worse"


def test_lr_claim_holds():
    rows = steps_rows(P, {"lr=1e-2": (3.0, 5), "lr=1e-3": (4.0, 5), "lr=1e-4": (3.5, 5), "lr=1e-5": (2.0, 5)})
    (claim,) = assess_lr(META, rows)
    assert claim["claim"] == f"[{P}] {LR_BEST}"
    assert claim["verdict"] == HOLDS
    assert claim["ours"] == ("lr=1e-2: 3, lr=1e-3: 4, lr=1e-4: 3.5, lr=1e-5: 2 "
                             "(final average reward; spread 50 %)")


def test_lr_claim_fails():
    rows = steps_rows(P, {"lr=1e-2": (3.0, 5), "lr=1e-3": (3.5, 5), "lr=1e-4": (4.0, 5), "lr=1e-5": (2.0, 5)})
    (claim,) = assess_lr(META, rows)
    assert claim["verdict"] == FAILS
    assert claim["ours"].startswith("lr=1e-2: 3, lr=1e-3: 3.5, lr=1e-4: 4, lr=1e-5: 2 ")
    # 1e-2 best: fails too (the claim is about 1e-3, not "some small lr")
    rows = steps_rows(P, {"lr=1e-2": (5.0, 5), "lr=1e-3": (3.5, 5), "lr=1e-4": (4.0, 5), "lr=1e-5": (2.0, 5)})
    assert assess_lr(META, rows)[0]["verdict"] == FAILS


# ---- fig_cdf (samples.csv rows) ---------------------------------------------------------------------
CDF_LABELS = [f"N_i={n}, K={k}, P_t={p} W" for p in (5, 30) for k in (4, 32) for n in (32, 64)]


def cdf_rows(median) -> list[dict]:
    """samples.csv rows: 9 steps (odd, so the median is exact) of median(n, k, p) + (step - 4) / 100."""
    out = []
    for curve in CDF_LABELS:
        n, k, p = (int(tok.split("=")[1].rstrip(",")) for tok in curve.replace(" W", "").split())
        for t in range(9):
            out.append({"panel": P, "curve": curve, "seed": 0, "step": t,
                        "average_reward": median(n, k, p) + (t - 4) / 100})
    assert set(out[0]) == set(CSV_FIELDS["cdf"])
    return out


POWER_CDF = "average rewards are larger with higher transmit power"
ELEMENTS_CDF = "average rewards are larger with more RIS elements (N_i 32 -> 64)"


def test_cdf_power_holds_elements_fail():
    # higher P_t raises the median, more elements lower it: each claim counted on its own pairs
    c = by_claim(assess_cdf(META, cdf_rows(lambda n, k, p: 10.0 + (p == 30) * 2.0 - (n == 64) * 1.0 + k / 32)))
    assert c[POWER_CDF]["verdict"] == HOLDS
    assert c[POWER_CDF]["ours"].startswith("median higher at 30 W in 4/4 (N_i, K) pairs; medians: "
                                           "N_i=32, K=4, P_t=5 W: 10.1, N_i=64, K=4, P_t=5 W: 9.12, ")
    assert c[ELEMENTS_CDF]["verdict"] == FAILS
    assert c[ELEMENTS_CDF]["ours"] == "median higher at N_i=64 in 0/4 (K, P_t) pairs"


def test_cdf_power_fails_elements_hold():
    c = by_claim(assess_cdf(META, cdf_rows(lambda n, k, p: 10.0 - (p == 30) * 2.0 + (n == 64) * 1.0)))
    assert c[POWER_CDF]["verdict"] == FAILS
    assert c[POWER_CDF]["ours"].startswith("median higher at 30 W in 0/4 (N_i, K) pairs")
    assert c[ELEMENTS_CDF]["verdict"] == HOLDS
    assert c[ELEMENTS_CDF]["ours"] == "median higher at N_i=64 in 4/4 (K, P_t) pairs"
    # 3 of 4 pairs: partly (only N_i=32 -> 64 at K=32, P_t=30 W goes the wrong way)
    c = by_claim(assess_cdf(META, cdf_rows(
        lambda n, k, p: 10.0 + (p == 30) * 2.0 + (n == 64) * (-0.5 if (k, p) == (32, 30) else 1.0))))
    assert c[ELEMENTS_CDF]["verdict"] == PARTLY
    assert c[ELEMENTS_CDF]["ours"] == "median higher at N_i=64 in 3/4 (K, P_t) pairs"
    assert c[POWER_CDF]["verdict"] == HOLDS


# ---- verdict helpers at their thresholds ------------------------------------------------------------
def test_magnitude_and_ordering_verdicts_at_thresholds():
    claimed = 0.5
    assert magnitude_verdict(0.25, claimed) == HOLDS  # factor 2 below: still holds
    assert magnitude_verdict(1.0, claimed) == HOLDS  # factor 2 above: still holds
    assert magnitude_verdict(0.5, claimed) == HOLDS
    assert magnitude_verdict(0.2499, claimed) == PARTLY
    assert magnitude_verdict(1.0001, claimed) == PARTLY
    assert magnitude_verdict(1e-9, claimed) == PARTLY  # tiny but the right sign
    assert magnitude_verdict(0.0, claimed) == FAILS
    assert magnitude_verdict(-0.5, claimed) == FAILS
    assert magnitude_verdict(math.nan, claimed) == UNTESTABLE
    assert magnitude_verdict(math.inf, claimed) == UNTESTABLE
    assert ordering_verdict(0, 0) == UNTESTABLE
    assert ordering_verdict(4, 4) == HOLDS
    assert ordering_verdict(3, 4) == PARTLY
    assert ordering_verdict(2, 4) == FAILS  # exactly half is not "most"
    assert ordering_verdict(3, 5) == PARTLY
    assert ordering_verdict(0, 4) == FAILS
    assert (HOLDS, PARTLY, FAILS, UNTESTABLE) == ("holds", "partly", "does not hold", "not testable")


@pytest.mark.parametrize("assess", [assess_power, assess_lr, assess_cdf])
def test_steps_assessors_one_claim_set_per_panel(assess):
    labels = {"P_t=5 W": (2.0, 5), "P_t=30 W": (3.0, 9)} if assess is assess_power else None
    if assess is assess_cdf:
        rows = cdf_rows(lambda n, k, p: float(n + p))
        rows += [{**r, "panel": "scenario=paper_aperture"} for r in rows]
        per_panel = 2
    else:
        labels = labels or {"lr=1e-3": (2.0, 5), "lr=1e-4": (1.0, 5)}
        rows = steps_rows(P, labels) + steps_rows("scenario=paper_aperture", labels)
        per_panel = 2 if assess is assess_power else 1
    claims = assess(META, rows)
    assert len(claims) == 2 * per_panel
    assert all(c["verdict"] == HOLDS for c in claims)
    assert [c["claim"].split("]")[0] for c in claims] == ["[scenario=paper"] * per_panel + [
        "[scenario=paper_aperture"] * per_panel
