"""placement=ends, the BS spacing key, the receiver-side extra loss and the single-user LoS link
budget of the issue's table (reference numbers computed with the project's own closed forms)."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from ris_thz.channel import (
    ScenarioConfig,
    carrier_phase,
    link_geometry,
    sample_channels,
    scenario_layout,
    validate_scenario,
    wavelength,
)
from ris_thz.experiments import calibrate

torch.set_num_threads(1)
C0 = 299_792_458.0  # m/s


def ends(num_hops: int, **kw) -> ScenarioConfig:
    base = dict(num_hops=num_hops, placement="ends", distance_m=10.0, ends_offset_m=1.0, ris_offset_m=2.0,
                element_model="aperture")
    return ScenarioConfig(**{**base, **kw})


@pytest.mark.parametrize("offset", [1.0, 0.7])
def test_ends_positions_for_one_two_three_hops(offset):
    d = 10.0
    lay = scenario_layout(ends(1, ends_offset_m=offset))
    assert torch.allclose(lay.ris_centres, torch.tensor([[-offset, 0.0, 0.0]], dtype=torch.float64))
    lay = scenario_layout(ends(2, ends_offset_m=offset))
    assert torch.allclose(lay.ris_centres, torch.tensor([[-offset, 0, 0], [d + offset, 0, 0]], dtype=torch.float64))
    lay = scenario_layout(ends(3, ends_offset_m=offset))
    mid_x = -offset + (d + 2 * offset) / 2
    want = torch.tensor([[-offset, 0, 0], [mid_x, 2.0, 0], [d + offset, 0, 0]], dtype=torch.float64)
    assert torch.allclose(lay.ris_centres, want)
    # the end RISs are ends_offset_m from the BS and from the user-cluster centre
    assert float((lay.ris_centres[0] - lay.bs_position).norm()) == pytest.approx(offset)
    assert float((lay.ris_centres[-1] - lay.user_centre).norm()) == pytest.approx(offset)


@pytest.mark.parametrize("hops", [1, 2, 3])
def test_ends_risses_are_broadside_and_face_the_link(hops):
    lay = scenario_layout(ends(hops))
    x = torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64)
    assert torch.allclose(lay.ris_normals[0], x)  # RIS 1 faces the BS and the users (+x)
    to_bs = (lay.bs_position - lay.ris_centres[0]) / (lay.bs_position - lay.ris_centres[0]).norm()
    assert float(lay.ris_normals[0] @ to_bs) == pytest.approx(1.0)  # BS at broadside
    if hops >= 2:
        assert torch.allclose(lay.ris_normals[-1], -x)
        to_users = lay.user_centre - lay.ris_centres[-1]
        assert float(lay.ris_normals[-1] @ to_users / to_users.norm()) == pytest.approx(1.0)
        to_first = lay.ris_centres[0] - lay.ris_centres[-1]
        assert float(lay.ris_normals[-1] @ to_first / to_first.norm()) > 0.9  # faces the chain, not away
    for i in range(hops):  # every element of an end RIS lies in its plane x = const (broadside to the axis)
        el = lay.ris_elements(i)
        if i in (0, hops - 1):
            assert torch.allclose(el[:, 0], lay.ris_centres[i, 0].expand(el.shape[0]))
    if hops == 3:  # the middle RIS sees both neighbours on its front side
        n = lay.ris_normals[1]
        for other in (lay.ris_centres[0], lay.ris_centres[2]):
            assert float(n @ (other - lay.ris_centres[1])) > 0


def test_ends_gain_is_broadside_on_both_end_links():
    """Pure LoS: the BS -> RIS 1 amplitude equals the aperture model's broadside value (cos = 1 on the RIS side)."""
    cfg = ends(2, rician_k_h=math.inf, rician_k_g=math.inf, rician_k_w=math.inf, users=1, user_spread_m=0.0,
               dtype="complex128", wavefront="planar")
    ch = sample_channels(cfg, 1, generator=torch.Generator().manual_seed(0))
    G = 4 * math.pi * cfg.element_spacing_wl ** 2  # aperture gain at broadside, one side
    kappa = ch.meta["kappa_per_m"]
    beta = lambda d: C0 / (4 * math.pi * cfg.frequency_hz * d) * math.exp(-0.5 * kappa * d)  # noqa: E731 (eq. modelthz2)
    assert float(ch.H[0].abs().mean()) == pytest.approx(beta(1.0) * math.sqrt(G), rel=1e-6)
    assert float(ch.H[1].abs().mean()) == pytest.approx(beta(12.0) * G, rel=1e-6)
    assert float(ch.g.abs().mean()) == pytest.approx(beta(1.0) * math.sqrt(G), rel=1e-6)


def test_new_keys_are_validated():
    for key in ("ends_offset_m", "bs_spacing_wavelengths"):
        with pytest.raises(ValueError, match=key):
            validate_scenario(ScenarioConfig(**{key: 0.0}))
    with pytest.raises(ValueError, match="extra_loss_db"):
        validate_scenario(ScenarioConfig(extra_loss_db=-1.0))
    validate_scenario(ends(3))


def test_bs_spacing_key_sets_the_ula_and_its_grating_lobe():
    lam = wavelength(120e9)
    for s in (0.5, 2.0):
        bs = scenario_layout(ScenarioConfig(bs_spacing_wavelengths=s)).bs_elements(8)
        assert torch.allclose((bs[1:] - bs[:-1]).norm(dim=-1), torch.full((7,), s * lam, dtype=torch.float64))
    assert ScenarioConfig().bs_spacing_wavelengths == 0.5
    # RIS spacing stays element_spacing_wl (2 lambda) whatever the BS spacing
    lay = scenario_layout(ScenarioConfig(num_hops=1, bs_spacing_wavelengths=0.5))
    el = lay.ris_elements(0)
    assert float((el[1] - el[0]).norm()) == pytest.approx(2.0 * lam)

    def steering(s, angle_deg):
        bs = scenario_layout(ScenarioConfig(bs_spacing_wavelengths=s)).bs_elements(8)
        a = math.radians(angle_deg)
        far = torch.tensor([[1e4 * math.cos(a), 1e4 * math.sin(a), 0.0]], dtype=torch.float64)
        geo = link_geometry(bs, far, wavefront="planar")
        return carrier_phase(geo.phase_distance, lam, torch.complex128)[0]  # [M]

    for s in (0.5, 2.0):  # adjacent-antenna phase step of a far user at 20 deg: 2 pi s sin(20 deg)
        v = steering(s, 20.0)
        step = torch.angle(v[1] * v[0].conj())
        want = math.remainder(2 * math.pi * s * math.sin(math.radians(20.0)), 2 * math.pi)
        assert float(step) == pytest.approx(want, abs=1e-6)
    overlap = lambda s: float((steering(s, 30.0) @ steering(s, 0.0).conj()).abs()) / 8  # noqa: E731
    assert overlap(2.0) == pytest.approx(1.0, abs=1e-6)  # 2 lambda: a grating lobe at 30 deg (sin = 1/2)
    assert overlap(0.5) < 1e-6  # lambda/2: orthogonal beams


def test_extra_loss_is_a_noise_figure_on_every_path():
    cfg = ends(2, users=2, rician_k_h=math.inf, rician_k_g=math.inf, rician_k_w=math.inf, dtype="complex128")
    gen = lambda: torch.Generator().manual_seed(3)  # noqa: E731
    a = sample_channels(cfg, 2, generator=gen())
    b = sample_channels(dataclasses.replace(cfg, extra_loss_db=20.0), 2, generator=gen())
    assert torch.allclose(b.g, a.g * 0.1) and torch.allclose(b.w, a.w * 0.1)
    assert torch.allclose(b.H[0], a.H[0]) and torch.allclose(b.H[1], a.H[1])
    snr_loss = calibrate.single_user_snr_db(dataclasses.replace(cfg, extra_loss_db=7.0), 10.0)
    snr_nf = calibrate.single_user_snr_db(dataclasses.replace(cfg, noise_figure_db=7.0), 10.0)
    assert snr_loss == pytest.approx(snr_nf, abs=1e-9)


def test_single_user_direct_snr_matches_the_closed_form():
    """No RIS: SNR = P_t M beta(d)^2 / sigma^2 (MRT over M antennas, far field), typed by hand: 10 W = 40 dBm,
    M = 8, FSPL 74.03 + 20 log10 d dB at 0.12 THz, absorption 1.759 dB/km (Kokkoniemi, the preset's 296 K / 50 %),
    noise -174 dBm/Hz + 10 log10(12 GHz) = -73.21 dBm. The notes' reference: 28.2 dB at 10 m."""
    sc = calibrate.preset("paper", num_hops=0)
    assert sc.noise_figure_db == 0.0 and sc.tx_power_w == 10.0 and sc.antennas == 8
    for d in (10.0, 882.0):
        want = 40.0 + 10 * math.log10(8) - (74.03 + 20 * math.log10(d)) - 1.759 * d / 1e3 - (-174 + 10 * math.log10(12e9))
        assert calibrate.single_user_snr_db(sc, d) == pytest.approx(want, abs=0.02)
    assert calibrate.single_user_snr_db(sc, 10.0) == pytest.approx(28.2, abs=0.05)
    assert calibrate.snr_threshold_db() == pytest.approx(-12.26, abs=0.005)


# ---- the single-user link-budget table (docs/figures.md), first two rows (single user, pure LoS, N_i = 128, M = 8, 10 W) ------------
def test_link_budget_literal_paper_row():
    """Literal `paper`: ~882 m with and without the (isotropic) RIS: the direct link carries everything."""
    sc = calibrate.preset("paper")
    r0 = calibrate.coverage_distance(dataclasses.replace(sc, num_hops=0))
    r1 = calibrate.coverage_distance(dataclasses.replace(sc, num_hops=1))
    assert r0 == pytest.approx(882.0, rel=0.01)
    assert r1 / r0 == pytest.approx(1.0, abs=0.01)


def test_link_budget_paper_aperture_row():
    """`paper_aperture` with the former 2-lambda BS spacing: the link budget gives 10.5 / 28.6 / 19.7 m (no RIS, 1, 2
    hops); lambda/2 (the new default) moves the one-hop range to ~29.9 m, no RIS is unchanged."""
    sc = calibrate.preset("paper_aperture", bs_spacing_wavelengths=2.0)
    got = [calibrate.coverage_distance(dataclasses.replace(sc, num_hops=i)) for i in (0, 1, 2)]
    for g, want in zip(got, (10.5, 28.6, 19.7)):
        assert g == pytest.approx(want, rel=0.02)
    assert got[2] < got[1]  # the chain layout: two hops reach less far than one


def test_paper_presets_compose():
    ends_sc = calibrate.preset("paper_ends")
    cal = calibrate.preset("paper_calibrated")
    assert (ends_sc.placement, ends_sc.element_model, ends_sc.direct_blockage_db) == ("ends", "aperture", 0.0)
    assert ends_sc.ends_offset_m == 1.0 and ends_sc.extra_loss_db == 0.0
    assert cal.placement == "ends" and 30.0 < cal.extra_loss_db < 50.0
    validate_scenario(cal)


def test_calibrated_crossings_fall_on_the_papers_axis():
    check = calibrate.calibration_check()
    cross = check["crossings"]
    assert all(1.0 <= cross[i] <= 20.0 + 1e-6 for i in (0, 1, 2))
    assert cross[0] < cross[1] < cross[2]  # no RIS < one hop < two hops under paper_calibrated
    assert abs(check["residual_pct"][2]) < 1.0  # the binding constraint: two hops at the axis end


# ---- REPORT: the "+50 %" claim against both no-RIS baselines, verdicts per geometry, the Rician regime ------
def _rows(panel: str, curves: dict[str, float]) -> list[dict]:
    """Throughput a / d on 4 channels at 1, 10, 20 m: the 1 Gbps range is ~a m."""
    out = []
    for curve, a in curves.items():
        for d in (1.0, 10.0, 20.0):
            for ch in range(4):
                v = a / d * (1.0 + 0.01 * (ch - 1.5))
                out.append({"panel": panel, "curve": curve, "method": "x", "distance_m": d, "channel": ch,
                            "sum_rate": v, "throughput_gbps": v, "solve_time_ms": 1.0})
    return out


def test_plus_50_is_judged_against_zf_and_the_best_no_ris():
    from ris_thz.experiments.report import ASSESSORS, HOLDS, PARTLY, geometry_table, headline_paragraph

    meta = {"figure": {"threshold_gbps": 1.0, "bootstrap": 20}, "budget": {"episodes": 1, "episode_steps": 40}}
    panel = "K=4 (feasible variant), scenario=paper_calibrated"
    # ZF reaches 8 m, WMMSE 12 m, two hops 12.5 m: +56 % over ZF (holds), +4 % over WMMSE (partly: right sign,
    # more than 2x below the claim)
    rows = _rows(panel, {"ZF without RIS": 8.0, "WMMSE without RIS (reference)": 12.0, "AO, single hop": 11.0,
                         "DRL, single hop": 10.5, "DRL, two hops": 12.5, "AO, two hops (reference)": 12.5})
    claims = ASSESSORS["fig_comparison"](meta, rows)
    by = {c["claim"].split("] ", 1)[1]: c for c in claims}
    assert by["two-hop DRL ~ +50 % coverage range vs ZF without RIS at 1 Gbps"]["verdict"] == HOLDS
    assert by["two-hop AO ~ +50 % coverage range vs the paper's ZF without RIS"]["verdict"] == HOLDS
    best = by["two-hop DRL ~ +50 % coverage range vs the best no-RIS precoder"]
    assert best["verdict"] == PARTLY and best["ours"].startswith("DRL, two hops vs WMMSE without RIS")
    lines, cells = geometry_table([dict(c, figure="fig_comparison") for c in claims])
    assert cells[("+50 % range vs the best no-RIS (two-hop AO)", "paper_calibrated")] == [f"{PARTLY} (K=4)"]
    assert "`paper_calibrated`" in lines[0]
    text = headline_paragraph(cells)
    assert "+50 % range vs the paper's ZF (two-hop DRL): holds under `paper_calibrated`" in text
    assert "+50 % range vs the best no-RIS (two-hop DRL): holds under none of `paper_calibrated`" in text


def test_rician_claims_carry_their_regime():
    from ris_thz.experiments.report import ASSESSORS

    meta = {"figure": {"threshold_gbps": 1.0, "bootstrap": 20}, "budget": {"episodes": 1, "episode_steps": 40}}
    curves = {f"AO, I={i}, K_H=K_g=K_w={k} (reference)": 10.0 + i + k for i in (1, 2) for k in (1, 10)}
    claims = ASSESSORS["fig_rician"](meta, _rows("scenario=paper_calibrated", curves) + _rows("scenario=paper", curves))
    assert any(c["claim"].endswith("(regime: coverage edge)") for c in claims)
    assert any(c["claim"].endswith("(regime: direct-link dominated)") for c in claims)
