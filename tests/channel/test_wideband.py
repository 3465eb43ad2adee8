"""Wideband OFDM channels and beamforming: per-subcarrier physics, tapped-delay correlation, beam squint
of a frequency-flat RIS against its closed form, the true-time-delay RIS, the wideband AO and S = 1 = narrowband."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from ris_thz.beamforming import solve
from ris_thz.beamforming.base import normalise
from ris_thz.beamforming.phases import quadratic_value, wmmse_phase_quadratic
from ris_thz.beamforming.wideband import (
    _blocks,
    band_phases,
    band_precoders,
    shared_wmmse,
    shared_wmmse_precoder_step,
    solve_wideband,
    wideband_ao,
)
from ris_thz.beamforming.wmmse import mmse_receivers_and_weights, wmmse_precoder_step
from ris_thz.channel import (
    SPEED_OF_LIGHT,
    ScenarioConfig,
    make_generator,
    molecular_absorption,
    sample_channels,
    scenario_layout,
    validate_scenario,
)
from ris_thz.channel.wideband import (
    sample_frequencies,
    sample_wideband,
    subcarrier_frequencies,
    tap_correlation,
    tap_frequency_response,
    tap_profile,
    tapped_nlos,
)
from ris_thz.experiments.wideband import squint_gains
from ris_thz.system import cascaded_channel, hop_factors, subcarrier_mean, sum_rate, tie_phases

torch.set_num_threads(1)
INF = math.inf


def los_single_user(**changes) -> ScenarioConfig:
    """M = K = 1, one RIS, pure LoS, direct link blocked, the user at the cluster centre."""
    base = dict(num_hops=1, users=1, antennas=1, ris_elements=64, subcarriers=16, bandwidth_hz=24e9,
                rician_k_h=INF, rician_k_g=INF, rician_k_w=INF, blockage_probability=1.0, user_spread_m=0.0,
                ris_facing="previous")
    base.update(changes)
    return ScenarioConfig(**base)


def channel_tensors(ch):
    return [*ch.H, ch.g, ch.w]


# ---- channel generation ----------------------------------------------------------------------------------------
def test_subcarrier_grid_centres_of_equal_sub_bands():
    f = subcarrier_frequencies(120e9, 12e9, 4)
    assert torch.allclose(f, torch.tensor([115.5e9, 118.5e9, 121.5e9, 124.5e9], dtype=torch.float64))
    assert subcarrier_frequencies(120e9, 12e9, 1).tolist() == [120e9]


@pytest.mark.parametrize("small_scale, subcarriers, delay_spread_s",
                         [("rician", 8, 0.0), ("rician", 1, 2e-9), ("multiray", 8, 2e-9)])
def test_wideband_sampler_at_the_carrier_is_the_narrowband_sampler_bit_for_bit(small_scale, subcarriers,
                                                                                delay_spread_s):
    """One tap (no delay spread, or S = 1: L = min(S, ...)) draws exactly the narrowband NLoS; the multiray
    model has no taps."""
    cfg = ScenarioConfig(num_hops=2, ris_elements=16, small_scale=small_scale, blockage_probability=0.3,
                         element_model="aperture", delay_spread_s=delay_spread_s, subcarriers=subcarriers)
    narrow = sample_channels(dataclasses.replace(cfg, subcarriers=1), 3, generator=make_generator(5))
    carrier = torch.tensor([cfg.frequency_hz], dtype=torch.float64)
    wide = sample_frequencies(cfg, 3, carrier, generator=make_generator(5))
    for a, b in zip(channel_tensors(narrow), channel_tensors(wide)):
        assert torch.equal(a, b)
    assert narrow.noise_power == wide.noise_power


def test_band_and_carrier_share_the_draws():
    cfg = ScenarioConfig(num_hops=1, ris_elements=16, subcarriers=4, delay_spread_s=1e-9)
    band, centre = sample_wideband(cfg, 3, generator=make_generator(1))
    alone = sample_channels(cfg, 3, generator=make_generator(1))
    for a, b in zip(channel_tensors(band), channel_tensors(alone)):
        assert torch.equal(a, b)
    assert band.meta["subcarriers"] == 4 and band.batch_size == 12 and centre.batch_size == 3
    flat = dataclasses.replace(cfg, delay_spread_s=0.0)  # one tap: the carrier's channel is the narrowband draw
    _, centre = sample_wideband(flat, 3, generator=make_generator(1))
    narrow = sample_channels(dataclasses.replace(flat, subcarriers=1), 3, generator=make_generator(1))
    for a, b in zip(channel_tensors(centre), channel_tensors(narrow)):
        assert torch.equal(a, b)


def test_spreading_absorption_and_los_phase_per_subcarrier():
    """Direct link BS -> user (planar wavefront, user on boresight): |w_s| = c / (4 pi f_s d) e^{-kappa(f_s) d / 2}
    with kappa(f_s) the absorption model at f_s, and arg w_s = -2 pi f_s d / c."""
    cfg = los_single_user(blockage_probability=0.0, wavefront="planar", distance_m=50.0, subcarriers=8)
    ch = sample_channels(cfg, 1, generator=make_generator(0))
    f = subcarrier_frequencies(cfg.frequency_hz, cfg.bandwidth_hz, cfg.subcarriers)
    kappa = molecular_absorption(f)
    assert torch.allclose(torch.tensor(ch.meta["kappa_per_m"], dtype=torch.float64), kappa, rtol=1e-12)
    assert float(kappa.max() / kappa.min()) > 1.05  # the band really spans different absorption
    d = cfg.distance_m
    expected = SPEED_OF_LIGHT / (4 * math.pi * f * d) * torch.exp(-0.5 * kappa * d)
    w = ch.w[:, 0, 0]
    assert torch.allclose(w.abs().double(), expected, rtol=1e-5)
    expected_phase = torch.polar(torch.ones_like(f), -2 * math.pi * ((f * d / SPEED_OF_LIGHT) % 1.0))
    assert torch.allclose((w / w.abs()).to(torch.complex128), expected_phase, atol=1e-5)


def test_aperture_element_gain_scales_with_frequency():
    """A physical element of side s lambda_c has area (s lambda_c)^2, so its gain 4 pi A / lambda^2 grows as f^2:
    the BS -> RIS amplitude of the aperture model over the isotropic one is prop. to f (one side, sqrt gain)."""
    iso = sample_channels(los_single_user(), 1, generator=make_generator(0))
    ap = sample_channels(los_single_user(element_model="aperture"), 1, generator=make_generator(0))
    ratio = (ap.H[0][:, 0, 0].abs() / iso.H[0][:, 0, 0].abs()).double()
    f = subcarrier_frequencies(120e9, 24e9, 16)
    assert torch.allclose(ratio / ratio[0], f / f[0], rtol=1e-5)


def test_aperture_link_amplitude_per_subcarrier_is_the_hand_closed_form():
    """BS -> RIS at broadside (the RIS faces the BS, planar wavefront): an element of side s lambda_c has gain
    4 pi (s lambda_c)^2 / lambda_s^2 at f_s, so |H_s| = lambda_s / (4 pi d) sqrt(4 pi) s lambda_c / lambda_s
    e^{-kappa_s d / 2} = s c / (2 sqrt(pi) f_c d) e^{-kappa_s d / 2}: the spreading loss's f cancels the gain's."""
    cfg = los_single_user(element_model="aperture", wavefront="planar", subcarriers=4)
    ch = sample_channels(cfg, 1, generator=make_generator(0))
    lay = scenario_layout(cfg)
    d = float((lay.ris_centres[0] - lay.bs_position).norm())
    kappa = torch.tensor(ch.meta["kappa_per_m"], dtype=torch.float64)
    want = cfg.element_spacing_wl * SPEED_OF_LIGHT / (2 * math.sqrt(math.pi) * cfg.frequency_hz * d) \
        * torch.exp(-0.5 * kappa * d)
    torch.testing.assert_close(ch.H[0][:, :, 0].abs().double(), want[:, None].expand(4, 64), rtol=1e-5, atol=0)


@pytest.mark.parametrize("link", ["w", "g"])
def test_nlos_keeps_its_excess_delay_phase_and_amplitude_across_the_band(link):
    """One tap (no delay spread), pure NLoS (K = 0): the draw at f_s is the carrier's draw X times
    e^{-j 2 pi (f_s - f_c) d / c} (d the element pair's LoS distance: the taps are excess delays after it) and the
    large-scale amplitude ratio, f_c / f_s e^{-(kappa_s - kappa_c) d / 2} for the isotropic direct link and
    e^{-(kappa_s - kappa_c) d / 2} for the aperture RIS -> user link (element gain ~ f^2 against spreading ~ 1/f^2).
    d from the layout's positions (spherical wavefront), the phase typed from the module's model."""
    aperture = link == "g"
    cfg = los_single_user(ris_elements=4, subcarriers=8, blockage_probability=0.0, rician_k_w=0.0, rician_k_g=0.0,
                          delay_spread_s=0.0, dtype="complex128",
                          element_model="aperture" if aperture else "isotropic", ris_facing="bisector")
    band, centre = sample_wideband(cfg, 2, generator=make_generator(0))
    lay = scenario_layout(cfg)
    f = subcarrier_frequencies(cfg.frequency_hz, cfg.bandwidth_hz, 8)
    if aperture:
        d = (lay.user_centre - lay.ris_elements(0)).norm(dim=-1)  # [N]
        ratio = band.g[:, 0, :].view(2, 8, 4) / centre.g[:, 0, :].unsqueeze(1)
    else:
        d = (lay.user_centre - lay.bs_position).norm(dim=-1).view(1)
        ratio = band.w[:, 0, :].view(2, 8, 1) / centre.w[:, 0, :].unsqueeze(1)
    df = (f - cfg.frequency_hz)[:, None]
    phase = torch.polar(torch.ones_like(df * d), -2 * math.pi * ((df * d / SPEED_OF_LIGHT) % 1.0))
    torch.testing.assert_close(ratio / ratio.abs(), phase.expand_as(ratio), rtol=0, atol=1e-9)
    dk = (molecular_absorption(f) - molecular_absorption(cfg.frequency_hz))[:, None]
    amp = torch.exp(-0.5 * dk * d) * (1.0 if aperture else cfg.frequency_hz / f[:, None])
    torch.testing.assert_close(ratio.abs(), amp.expand_as(ratio), rtol=1e-9, atol=0)


def test_extra_loss_db_scales_every_user_link_on_every_subcarrier():
    """scenario.extra_loss_db = 20 dB on the wideband path: g and w x 10^(-20/20) = 0.1 on every subcarrier, the
    RIS chain H untouched (the same draws otherwise)."""
    cfg = ScenarioConfig(num_hops=1, ris_elements=8, users=2, antennas=2, subcarriers=4, delay_spread_s=1e-9,
                         dtype="complex128")
    a = sample_channels(cfg, 2, generator=make_generator(3))
    b = sample_channels(dataclasses.replace(cfg, extra_loss_db=20.0), 2, generator=make_generator(3))
    assert b.meta["subcarriers"] == 4
    torch.testing.assert_close(b.g, 0.1 * a.g, rtol=1e-12, atol=0)
    torch.testing.assert_close(b.w, 0.1 * a.w, rtol=1e-12, atol=0)
    assert torch.equal(b.H[0], a.H[0])


def test_tap_profile_and_correlation_match_the_closed_form():
    tau, p = tap_profile(2e-9, 12e9, 16)
    assert abs(float(p.sum()) - 1) < 1e-12 and tau.shape[0] == 16  # capped at S taps
    assert torch.allclose(p[1:] / p[:-1], torch.full_like(p[1:], math.exp(-1 / (12e9 * 2e-9))))
    tau0, p0 = tap_profile(0.0, 12e9, 16)
    assert tau0.tolist() == [0.0] and p0.tolist() == [1.0]
    f = subcarrier_frequencies(120e9, 12e9, 8) - 120e9
    resp = tap_frequency_response(f, *tap_profile(0.3e-9, 12e9, 8))
    x = tapped_nlos((40000, 1), resp, make_generator(3), torch.device("cpu"), torch.complex128)[..., 0]  # [B, F]
    empirical = (x.unsqueeze(-1) * x.conj().unsqueeze(-2)).mean(0)
    closed = tap_correlation(f, *tap_profile(0.3e-9, 12e9, 8))
    assert (empirical - closed).abs().max() < 0.03  # Monte Carlo, 40 000 draws: std ~ 0.005
    assert closed[0, -1].abs() < 0.8 and abs(float(closed[0, 0].real) - 1) < 1e-12  # decorrelates across the band


def test_nlos_power_per_subcarrier_is_the_large_scale_gain():
    cfg = los_single_user(rician_k_g=0.0, delay_spread_s=1e-9, subcarriers=4, bandwidth_hz=12e9)
    ch = sample_channels(cfg, 4000, generator=make_generator(2))
    los = sample_channels(dataclasses.replace(cfg, rician_k_g=INF), 1, generator=make_generator(2))
    power = ch.g.abs().square().view(4000, 4, -1).mean(0)  # [S, N]
    beta = los.g.abs().square().view(4, -1)
    assert ((power / beta) - 1).abs().mean() < 0.03


def test_bad_wideband_keys_raise_naming_the_key():
    with pytest.raises(ValueError, match="subcarriers: must be an integer >= 1"):
        validate_scenario(ScenarioConfig(subcarriers=0))
    with pytest.raises(ValueError, match="delay_spread_s: must be a finite number >= 0"):
        validate_scenario(ScenarioConfig(delay_spread_s=-1.0))
    with pytest.raises(ValueError, match="bandwidth_hz: must be < 2 frequency_hz"):
        validate_scenario(ScenarioConfig(subcarriers=4, bandwidth_hz=300e9))
    with pytest.raises(ValueError, match="subcarriers: has no effect for kind=iid"):
        validate_scenario(ScenarioConfig(kind="iid", subcarriers=4))


# ---- beam squint and the true-time-delay RIS -------------------------------------------------------------------
@pytest.mark.parametrize("ris_elements, wavefront", [(64, "planar"), (128, "spherical"), (4, "planar")])
def test_centre_design_gain_matches_the_closed_form_squint_loss_and_ttd_removes_it(ris_elements, wavefront):
    """Single user, LoS, RIS designed at f_c: the gain at f_s over the coherent gain is the UPA array factor of
    the phase error eps_n = 2 pi (f_s - f_c) / c (r_n - r_c) . (u_in - u_out), a product of two Dirichlet kernels."""
    cfg = los_single_user(ris_elements=ris_elements, wavefront=wavefront)
    band, centre = sample_wideband(cfg, 1, generator=make_generator(0))
    c = centre.g[:, 0, :] * centre.H[0][:, :, 0]
    theta = [c.conj() / c.abs()]  # the coherent design at the carrier
    ideal = (band.g[:, 0, :] * band.H[0][:, :, 0]).abs().sum(-1)
    gains = {}
    for ttd in (False, True):
        h = cascaded_channel(band.H, band.g, band.w, band_phases(theta, band, ttd))[:, 0, 0]
        gains[ttd] = (h.abs() / ideal).square().double()
    measured, closed = squint_gains(cfg)  # the closed form lives in experiments.wideband (one place)
    assert torch.allclose(gains[False], measured)  # the same channel-model gain through the designs' phase path
    assert torch.allclose(gains[False], closed, rtol=0.01, atol=1e-4)
    if ris_elements >= 64:
        assert float(closed.min()) < 0.05  # the band edge really loses (> 13 dB)
    assert torch.allclose(gains[True], torch.ones_like(closed), atol=1e-3)


# ---- wideband objective and solvers ----------------------------------------------------------------------------
def small_band(S=4, hops=1, **changes):
    cfg = ScenarioConfig(num_hops=hops, ris_elements=16, users=2, antennas=4, subcarriers=S, bandwidth_hz=24e9,
                         element_model="aperture", direct_blockage_db=40.0, ris_facing="previous",
                         delay_spread_s=1e-9, **changes)
    return cfg, *sample_wideband(cfg, 3, generator=make_generator(4))


def test_wideband_ao_is_monotone_and_its_phase_step_lowers_the_summed_quadratic():
    cfg, band, centre = small_band(hops=2)
    S = 4
    problem, _ = normalise(band, 10.0, None, make_generator(0))
    theta0 = [torch.polar(torch.ones(3, n), torch.rand(3, n, generator=make_generator(1)) * 6.283).to(band.dtype)
              for n in (16, 16)]
    out = wideband_ao(problem, S, theta0, max_iters=8, tol=0.0, guard=False)
    hist = out["history"]
    assert bool((hist[1:] >= hist[:-1] - 1e-4 * hist[:-1].abs()).all())
    assert bool((hist[-1] > hist[0] * 1.05).all())
    # the phase step alone: the quadratic summed over the S subcarriers never rises
    from ris_thz.beamforming.phases import element_sweep
    rows = [tie_phases(t, S) for t in theta0]
    h = problem.h_eff(rows)
    F = band_precoders(h, S, "ofdm", iters=3)
    u, omega, _ = mmse_receivers_and_weights(h, F, 1.0, 1.0)
    R, L = hop_factors(problem.H, problem.g, rows, 0)
    A, b = wmmse_phase_quadratic(R, L, problem.w, F, u, omega)
    A, b = A.view(3, S, 16, 16).sum(1), b.view(3, S, 16).sum(1)
    new = element_sweep(theta0[0], A, b)
    assert bool((quadratic_value(new, A, b) <= quadratic_value(theta0[0], A, b) + 1e-4).all())


def test_shared_precoder_step_is_the_narrowband_step_for_one_subcarrier_and_monotone():
    cfg, band, centre = small_band()
    problem, _ = normalise(centre, 10.0, None, make_generator(0))
    theta = [torch.ones(3, 16, dtype=centre.dtype)]
    h = problem.h_eff(theta)
    F0 = band_precoders(h, 1, "ofdm", iters=1)
    u, omega, _ = mmse_receivers_and_weights(h, F0, 1.0, 1.0)
    assert torch.allclose(shared_wmmse_precoder_step(h, u, omega, 1), wmmse_precoder_step(h, u, omega, 1.0, 1.0),
                          atol=1e-6)
    wprob, _ = normalise(band, 10.0, None, make_generator(0))
    hw = wprob.h_eff([tie_phases(theta[0], 4)])
    rates = [subcarrier_mean(_blocks(hw, tie_phases(shared_wmmse(hw, 4, it), 4))[2], 4) for it in (1, 3, 10)]
    assert bool((rates[1] >= rates[0] - 1e-5).all() and (rates[2] >= rates[1] - 1e-5).all())


def test_one_subcarrier_reproduces_the_narrowband_numbers():
    cfg, band, centre = small_band(S=1)
    centre_only = dataclasses.replace(centre, meta=dict(centre.meta))
    ao = solve("ao", centre, power=10.0, seed=0)
    out = solve_wideband(centre_only, centre, power=10.0, design="center", precoder="shared", seed=0)
    assert torch.equal(out["rate"], ao.sum_rate)
    wm = solve("wmmse", centre, power=10.0, phases=ao.phases, max_iters=100, tol=1e-7)
    ofdm = solve_wideband(centre_only, centre, power=10.0, design="center", precoder="ofdm", seed=0)
    assert bool((ofdm["rate"] >= wm.sum_rate - 1e-5).all())  # WMMSE from ZF-WF and from AO's F: the better
    h = cascaded_channel(centre.H, centre.g, centre.w, ao.phases)
    assert torch.equal(subcarrier_mean(sum_rate(h, ao.F, centre.noise_tensor()), 1), ao.sum_rate)


def test_flat_channel_gives_the_narrowband_rate_for_any_subcarrier_count():
    """Frequency-flat channel copied on S rows: the band rate is the narrowband rate (power P_t / S against
    noise sigma^2 / S per subcarrier is the SINR of P_t against sigma^2)."""
    cfg, band, centre = small_band(S=1)
    S = 5
    rep = dataclasses.replace(centre, H=[h.repeat_interleave(S, 0) for h in centre.H],
                              g=centre.g.repeat_interleave(S, 0), w=centre.w.repeat_interleave(S, 0),
                              meta=dict(centre.meta, subcarriers=S))
    ao = solve("ao", centre, power=10.0, seed=0)
    F_rows = tie_phases(ao.F, S)
    rows = band_phases(ao.phases, rep)
    h = cascaded_channel(rep.H, rep.g, rep.w, rows)
    rate = subcarrier_mean(sum_rate(h, F_rows, rep.noise_tensor()), S)
    assert torch.allclose(rate, ao.sum_rate, rtol=1e-6)


def numpy_band_rate(band, phases_rows, F) -> np.ndarray:
    """(1 / S) sum_s sum_k log2(1 + SINR_ks) of (phases per row, F per row) on a wideband Channels, one row and
    one user at a time with explicit diagonal matrices (eqs. sys_1, sys_3, sys_6): the test's own twin."""
    S = band.meta["subcarriers"]
    H = [h.numpy().astype(complex) for h in band.H]
    g, w, F = band.g.numpy().astype(complex), band.w.numpy().astype(complex), F.numpy().astype(complex)
    th = [t.numpy().astype(complex) for t in phases_rows]
    rows, K, _ = w.shape
    rates = np.zeros(rows)
    for r in range(rows):
        chain = H[0][r]
        for i in range(1, len(H)):
            chain = H[i][r] @ np.diag(th[i - 1][r]) @ chain
        h = g[r] @ np.diag(th[-1][r]) @ chain + w[r]  # [K, M]
        G = np.abs(h @ F[r]) ** 2
        for k in range(K):
            rates[r] += np.log2(1 + G[k, k] / (G[k].sum() - G[k, k] + band.noise_power))
    return rates.reshape(-1, S).mean(1)


def test_designs_order_on_a_squinting_band():
    """One user, one antenna, 64-element LoS RIS over 24 GHz: the coherent bound is the closed form
    mean_s log2(1 + P (sum_n |g_sn H_sn|)^2 / sigma^2) (all element terms in phase on every subcarrier). A
    frequency-selective RIS (per subcarrier AO) and the true-time-delay RIS reach it; a frequency-flat one cannot:
    the centre design loses the band edges to squint and the wideband AO recovers part of that (none of these
    orderings holds by construction; measured: centre 1.63, wideband 1.88, bound 3.17 bit/s/Hz)."""
    cfg = los_single_user(subcarriers=4)
    band, centre = sample_wideband(cfg, 1, generator=make_generator(0))
    P = 1e5
    coherent = (band.g[:, 0, :] * band.H[0][:, :, 0]).abs().sum(-1).double()
    bound = float(torch.log2(1 + P * coherent ** 2 / band.noise_power).mean())
    out = {d: solve_wideband(band, centre, power=P, design=d, seed=0) for d in ("center", "wideband", "per_subcarrier")}
    rate = {d: float(o["rate"]) for d, o in out.items()}
    rate["ttd"] = float(solve_wideband(band, centre, power=P, design="center", ris_ttd=True, seed=0)["rate"])
    assert rate["per_subcarrier"] == pytest.approx(bound, rel=1e-4)
    assert rate["ttd"] == pytest.approx(bound, rel=1e-3)  # N = 64: residual TTD gain error < 1e-3 (squint test)
    assert rate["center"] + 0.1 < rate["wideband"] < bound - 0.5
    for d in ("center", "wideband"):  # the reported band rate is the twin's for the returned phases and F
        o = out[d]
        assert float(o["rate"]) == pytest.approx(numpy_band_rate(band, o["phases_rows"], o["F"])[0], rel=1e-5)
    # M = K = 1: one shared precoder is as good as one per subcarrier (a scalar of modulus sqrt(P))
    shared = solve_wideband(band, centre, power=P, design="wideband", precoder="shared", seed=0)
    assert float(shared["rate"]) == pytest.approx(rate["wideband"], rel=1e-5)
    with pytest.raises(ValueError, match="design"):
        solve_wideband(band, centre, power=P, design="nope")
    with pytest.raises(ValueError, match="ris_ttd"):
        solve_wideband(band, centre, power=P, design="wideband", ris_ttd=True)


def test_shared_precoder_wideband_design_is_one_full_power_precoder_scored_over_the_band():
    """design=wideband, precoder=shared: one F per realisation on all its S rows, tr(F F^H) = P_t, and the band
    rate is the numpy twin's for the returned phases and F; extra_starts only ever adds candidates."""
    cfg, band, centre = small_band(S=4)
    out = solve_wideband(band, centre, power=10.0, design="wideband", precoder="shared", seed=0,
                         ao_options={"restarts": 1, "max_iters": 10}, wideband_iters=5, wmmse_iters=10)
    F = out["F"].view(3, 4, 4, 2)
    assert torch.equal(F, F[:, :1].expand_as(F))  # the same precoder on every subcarrier of a realisation
    torch.testing.assert_close(out["F"].abs().square().sum((-2, -1)), torch.full((12,), 10.0), rtol=1e-5, atol=0)
    assert all(torch.equal(r.view(3, 4, -1), r.view(3, 4, -1)[:, :1].expand(3, 4, r.shape[-1]))
               for r in out["phases_rows"])  # a frequency-flat RIS
    np.testing.assert_allclose(out["rate"].numpy(), numpy_band_rate(band, out["phases_rows"], out["F"]), rtol=1e-5)
    with pytest.raises(ValueError, match="extra_starts"):
        solve_wideband(band, centre, power=10.0, design="wideband", extra_starts=(4,))


def test_ris_tilt_turns_every_normal_about_the_vertical():
    base = scenario_layout(ScenarioConfig(num_hops=2))
    tilted = scenario_layout(ScenarioConfig(num_hops=2, ris_tilt_deg=30.0))
    cos = (base.ris_normals * tilted.ris_normals).sum(-1)
    assert torch.allclose(cos, torch.full_like(cos, math.cos(math.radians(30.0))), atol=1e-12)
    assert torch.allclose(tilted.ris_normals.norm(dim=-1), torch.ones(2, dtype=torch.float64))
    cross_z = base.ris_normals[:, 0] * tilted.ris_normals[:, 1] - base.ris_normals[:, 1] * tilted.ris_normals[:, 0]
    assert bool((cross_z > 0).all())  # counter-clockwise
    with pytest.raises(ValueError, match=r"ris_tilt_deg: must be in \[-80, 80\]"):
        validate_scenario(ScenarioConfig(ris_tilt_deg=95.0))


# ---- fig_wideband: summaries, verdicts, plot (synthetic rows; the figure itself runs in test_figures_*) ----------
def synthetic_rows(centre_factor: float) -> tuple[dict, list[dict]]:
    """Throughput T(d) = 100 (10 / d)^2 Gbps for the TTD curve and centre_factor x that for the centre design."""
    rows = []
    for method, factor in (("center", centre_factor), ("ttd", 1.0)):
        for bw in (1.0, 12.0):
            for d in (10.0, 50.0, 100.0, 200.0):
                for ch in range(2):
                    tp = factor * 100.0 * (10.0 / d) ** 2
                    rows.append({"panel": "P", "curve": method.upper(), "method": method, "sweep": "bandwidth",
                                 "bandwidth_ghz": bw, "ris_elements": 64.0, "distance_m": d, "channel": float(ch),
                                 "sum_rate": tp / bw, "throughput_gbps": tp, "solve_time_ms": 1.0})
    meta = {"figure": {"name": "fig_wideband", "num_channels": 2, "threshold_gbps": 1.0, "title": "t",
                       "wideband": {"ref_distance": 10.0, "ref_bandwidth_ghz": 12.0, "subcarriers": 4}}}
    return meta, rows


def test_wideband_verdict_ranges_and_plot(tmp_path):
    from ris_thz.experiments.wideband import assess_wideband, plot_wideband_figure, summary, table_lines

    meta, rows = synthetic_rows(1.0)
    item = summary(meta, rows)["P"]["CENTER"]["bandwidth"]
    # T(d) = 1 Gbps between the samples 50 m (4 Gbps) and 100 m (1 Gbps): the last sample at/above is d = 100 m,
    # then linear to 200 m (0.25): the range is exactly 100 m
    assert item[1][0] == 12.0 and abs(item[1][1] - 100.0) < 1e-9 and abs(item[1][2] - 100.0) < 1e-9
    assert assess_wideband(meta, rows)[0]["verdict"] == "holds"
    meta, rows = synthetic_rows(0.8)
    claim = assess_wideband(meta, rows)[0]
    assert claim["verdict"] == "does not hold" and "80.0 %" in claim["ours"]
    assert any("| P | CENTER |" in line for line in table_lines(meta, rows))
    assert plot_wideband_figure(meta, rows, tmp_path / "w.png").stat().st_size > 0


def test_fig_wideband_one_part_runs_end_to_end(tmp_path):
    """figure.part = 3: the TTD curve of the chain panel, one channel, one bandwidth, 2 subcarriers."""
    from ris_thz.experiments.plotting import plot_figure
    from ris_thz.experiments.runner import load_figure, run_figure

    fig_dir = run_figure("fig_wideband", "smoke", tmp_path, [
        "figure.part=3", "figure.num_channels=1", "figure.wideband.bandwidths_ghz=[12.0]",
        "figure.wideband.subcarriers=2", "scenario_plots=false", "figure.solver_options.ao.restarts=1"], progress=False)
    meta, rows = load_figure(fig_dir)
    assert {r["method"] for r in rows} == {"ttd"} and {r["bandwidth_ghz"] for r in rows} == {12.0}
    assert sorted({r["distance_m"] for r in rows}) == [5.0, 10.0, 20.0, 40.0]  # the panel's own distances
    assert all(r["throughput_gbps"] == pytest.approx(12.0 * r["sum_rate"]) for r in rows)
    assert plot_figure(fig_dir).exists()
