"""REPORT claims on two curve families: AO reference and DRL judged separately, the verdict names the family."""

from ris_thz.experiments.plotting import curve_colours
from ris_thz.experiments.report import FAILS, HOLDS, assess_rician, assess_settings
from ris_thz.experiments.runner import family, label_values, setting

META = {"figure": {"threshold_gbps": 1.0, "bootstrap": 20}, "budget": {"episodes": 1, "episode_steps": 40}}
D = [1.0, 10.0, 20.0]


def rows_for(curves: dict[str, float], panel: str = "P") -> list[dict]:
    """Throughput A/d on 4 channels (+-1 %) per curve: the coverage range at 1 Gbps is ~A (capped by sampling)."""
    out = []
    for curve, a in curves.items():
        for d in D:
            for ch in range(4):
                v = a / d * (1.0 + 0.01 * (ch - 1.5))
                out.append({"panel": panel, "curve": curve, "method": curve.split(",")[0].lower(),
                            "distance_m": d, "channel": ch, "sum_rate": v, "throughput_gbps": v,
                            "solve_time_ms": 1.0})
    return out


def test_label_helpers():
    assert family("AO, N_i=128, K=4 (reference)") == "AO" and family("DRL, I=2, K_H=K_g=K_w=10") == "DRL"
    assert setting("AO, N_i=128, K=4 (reference)") == "N_i=128, K=4"
    assert label_values("AO, I=2, K_H=K_g=K_w=10 (reference)") == {"I": "2", "K_H": "10"}
    assert label_values("N_i=32, K=4, P_t=5 W") == {"N_i": "32", "K": "4", "P_t": "5"}
    col = curve_colours(["DRL, two hops", "WMMSE without RIS (reference)", "AO, two hops (reference)"])
    assert col["AO, two hops (reference)"] == col["DRL, two hops"] != col["WMMSE without RIS (reference)"]


def test_settings_claims_name_both_families():
    curves = {}
    for n, k in [(64, 4), (128, 4), (64, 32), (128, 32)]:
        curves[f"DRL, N_i={n}, K={k}"] = 10.0  # DRL: no gain from anything
        curves[f"AO, N_i={n}, K={k} (reference)"] = 10.0 * (1.38 if n == 128 else 1.0) * (1.2 if k == 32 else 1.0)
    claims = assess_settings(META, rows_for(curves))
    assert len(claims) == 3
    rng4, _, order = claims
    assert rng4["ours"].startswith("AO reference: +") and "; DRL (40 steps): " in rng4["ours"]
    assert rng4["verdict"] == f"{HOLDS} (AO) / {FAILS} (DRL, 40 steps)"
    assert order["verdict"] == f"{HOLDS} (AO) / {FAILS} (DRL, 40 steps)"
    assert "4/4 as claimed" in order["ours"] and "0/4 as claimed" in order["ours"]


def test_rician_claims_and_drl_only_dirs():
    curves = {}
    for i, kf in [(1, 1), (1, 10), (2, 1), (2, 10)]:
        curves[f"DRL, I={i}, K_H=K_g=K_w={kf}"] = 20.0 - i - kf  # DRL: K-factor 10 lower, I=1 highest
        curves[f"AO, I={i}, K_H=K_g=K_w={kf} (reference)"] = 10.0 + i + kf
    ordering, highest = assess_rician(META, rows_for(curves))
    assert ordering["verdict"] == highest["verdict"] == f"{HOLDS} (AO) / {FAILS} (DRL, 40 steps)"
    assert "highest: I=2, K_H=K_g=K_w=10" in highest["ours"] and "highest: I=1, K_H=K_g=K_w=1" in highest["ours"]
    # figure dirs from before the AO reference curves: DRL judged alone
    drl_only = {c: a for c, a in curves.items() if c.startswith("DRL")}
    ordering, _ = assess_rician(META, rows_for(drl_only))
    assert ordering["verdict"] == f"{FAILS} (DRL, 40 steps)" and "AO" not in ordering["ours"]
