"""sample_channels: shapes, seeds, devices, Rician statistics, the rank-one closed form, validation, presets."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from ris_thz.channel import (
    Channels,
    ScenarioConfig,
    as_scenario_config,
    make_generator,
    molecular_absorption,
    noise_power_w,
    sample_channels,
    scenario_layout,
    tx_power_w,
    validate_scenario,
)
from ris_thz.system import cascaded_channel

CONF = Path(__file__).resolve().parents[2] / "conf"
C0 = 299_792_458.0  # m/s


def friis_amplitude(f_hz: float, d_m, kappa_per_m: float):
    """The paper's per-hop LoS amplitude typed from eqs. modelthz2-3 (not the project's los_gain):
    beta = c / (4 pi f d) e^{-kappa d / 2}."""
    return C0 / (4 * math.pi * f_hz * d_m) * torch.exp(-0.5 * kappa_per_m * d_m)
DEVICES = ["cpu", pytest.param("cuda", marks=pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA"))]


def small(**kw) -> ScenarioConfig:
    base = dict(num_hops=2, users=3, antennas=4, ris_elements=16)
    base.update(kw)
    return ScenarioConfig(**base)


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("dtype", ["complex64", "complex128"])
@pytest.mark.parametrize("small_scale", ["rician", "multiray"])
@pytest.mark.parametrize("num_hops", [0, 1, 3])
def test_shapes_dtypes_devices(num_hops, small_scale, dtype, device):
    cfg = small(num_hops=num_hops, small_scale=small_scale, dtype=dtype, ris_elements=12, ris_rows=3)
    ch = sample_channels(cfg, 5, generator=make_generator(0, device))
    assert isinstance(ch, Channels)
    assert [tuple(h.shape) for h in ch.H] == [(5, 12, 4)] + [(5, 12, 12)] * (num_hops - 1) if num_hops else ch.H == []
    assert ch.g.shape == (5, 3, 12 if num_hops else 0)
    assert ch.w.shape == (5, 3, 4)
    assert ch.dtype == getattr(torch, dtype) and ch.device.type == device
    assert all(torch.isfinite(t).all() for t in (*ch.H, ch.g, ch.w))
    assert ch.noise_power == pytest.approx(noise_power_w(12e9))


@pytest.mark.parametrize("kind", ["geometric", "iid"])
def test_seed_reproduces(kind):
    cfg = small(kind=kind, small_scale="multiray" if kind == "geometric" else "rician")
    a = sample_channels(cfg, 4, generator=make_generator(7))
    b = sample_channels(cfg, 4, generator=make_generator(7))
    c = sample_channels(cfg, 4, generator=make_generator(8))
    for x, y, z in zip((*a.H, a.g, a.w), (*b.H, b.g, b.w), (*c.H, c.g, c.w)):
        assert torch.equal(x, y) and not torch.equal(x, z)


def test_iid_kind_and_tx_power():
    cfg = ScenarioConfig(kind="iid", num_hops=1, users=4, antennas=4, ris_elements=4, snr_db=30.0)
    ch = sample_channels(cfg, 4000, generator=make_generator(0))
    assert ch.noise_power == 1.0 and tx_power_w(cfg) == pytest.approx(1000.0)
    assert float(ch.w.abs().square().mean()) == pytest.approx(1.0, rel=0.03)
    assert tx_power_w(ScenarioConfig(tx_power_w=10.0)) == 10.0


def test_rician_power_and_k_factor_monte_carlo():
    # Users pinned at the user centre (LoS fixed): the sample mean is the LoS part, the spread the scattered part.
    cfg = ScenarioConfig(num_hops=1, users=2, antennas=2, ris_elements=4, user_spread_m=0.0,
                         rician_k_h=3.0, rician_k_g=0.5, rician_k_w=8.0, dtype="complex128")
    ch = sample_channels(cfg, 20000, generator=make_generator(2))
    los_only = sample_channels(dataclasses.replace(cfg, rician_k_h=math.inf, rician_k_g=math.inf,
                                                   rician_k_w=math.inf), 1, generator=make_generator(2))
    for h, beta_amp, k in ((ch.H[0], los_only.H[0][0], 3.0), (ch.g, los_only.g[0], 0.5), (ch.w, los_only.w[0], 8.0)):
        beta = beta_amp.abs().square()
        power = h.abs().square().mean(0)
        assert torch.allclose(power / beta, torch.ones_like(beta), rtol=0.04)  # E|h|^2 = beta
        mean = h.mean(0)
        k_hat = mean.abs().square() / (h - mean).abs().square().mean(0)
        assert torch.allclose(k_hat, torch.full_like(k_hat, k), rtol=0.08)
        assert torch.allclose(mean / beta_amp, torch.full_like(mean, math.sqrt(k / (k + 1))), atol=0.03)


@pytest.mark.parametrize("num_hops", [1, 2, 3])
def test_rank_one_closed_form(num_hops):
    """Pure LoS, planar far field, isotropic elements, aligned phases: |h|^2 = M prod N_i^2 prod beta_i^2."""
    cfg = ScenarioConfig(num_hops=num_hops, users=1, antennas=8, ris_elements=16, user_spread_m=0.0,
                         distance_m=20.0, wavefront="planar", blockage_probability=1.0, dtype="complex128",
                         rician_k_h=math.inf, rician_k_g=math.inf, rician_k_w=math.inf)
    ch = sample_channels(cfg, 2, generator=make_generator(0))
    assert float(ch.w.abs().max()) == 0.0  # direct link blocked
    # Align analytically: each H_i = beta a b^T, so theta_i,n = conj phase of (next link's column n * this row n).
    links = ch.H + [ch.g]
    phases = [torch.exp(-1j * (links[i + 1][:, 0, :].angle() + links[i][:, :, 0].angle())) for i in range(num_hops)]
    h = cascaded_channel(ch.H, ch.g, ch.w, phases)
    layout = scenario_layout(cfg)
    nodes = torch.cat([layout.bs_position[None], layout.ris_centres, layout.user_centre[None]])
    hop_distances = (nodes[1:] - nodes[:-1]).norm(dim=-1)
    beta = friis_amplitude(cfg.frequency_hz, hop_distances, molecular_absorption(cfg.frequency_hz))
    closed = cfg.antennas * cfg.ris_elements ** (2 * num_hops) * float(beta.prod()) ** 2
    gain = h.abs().square().sum(-1)[:, 0]
    assert torch.allclose(gain, torch.full_like(gain, closed), rtol=1e-9)
    # random phases lose the coherent gain
    rand = [torch.exp(2j * math.pi * torch.rand(p.shape, dtype=torch.float64)) for p in phases]
    assert float(cascaded_channel(ch.H, ch.g, ch.w, rand).abs().square().sum()) < 0.5 * float(gain.sum())


def test_spherical_near_field_below_planar_closed_form():
    cfg = ScenarioConfig(num_hops=1, users=1, antennas=8, ris_elements=128, user_spread_m=0.0, distance_m=4.0,
                         blockage_probability=1.0, dtype="complex128", rician_k_h=math.inf, rician_k_g=math.inf)
    ch = sample_channels(cfg, 1)
    # Optimal single-user gain for fixed phases: MRT on the best RIS phases is not closed form; the
    # element-wise alignment for column 0 of the BS still gives a positive gain below M N^2 beta^2.
    phases = [torch.exp(-1j * (ch.g[:, 0, :].angle() + ch.H[0][:, :, 0].angle()))]
    gain = float(cascaded_channel(ch.H, ch.g, ch.w, phases).abs().square().sum())
    nodes = torch.cat([scenario_layout(cfg).bs_position[None], scenario_layout(cfg).ris_centres,
                       scenario_layout(cfg).user_centre[None]])
    beta = friis_amplitude(cfg.frequency_hz, (nodes[1:] - nodes[:-1]).norm(dim=-1), molecular_absorption(120e9))
    closed = 8 * 128**2 * float(beta.prod()) ** 2
    assert 0.3 * closed < gain < closed


def test_blockage():
    cfg = small(direct_blockage_db=20.0, rician_k_w=math.inf)
    free = sample_channels(small(rician_k_w=math.inf), 3, generator=make_generator(0))
    att = sample_channels(cfg, 3, generator=make_generator(0))
    assert torch.allclose(att.w, free.w * 0.1, rtol=1e-5)
    half = sample_channels(small(users=50, blockage_probability=0.5), 40, generator=make_generator(0))
    blocked = (half.w.abs().sum(-1) == 0).double().mean()
    assert float(blocked) == pytest.approx(0.5, abs=0.05)


def test_element_models_change_gains_by_the_expected_order():
    base = dict(num_hops=1, users=1, antennas=1, ris_elements=64, rician_k_h=math.inf, rician_k_g=math.inf,
                user_spread_m=0.0)
    amp = {m: sample_channels(ScenarioConfig(element_model=m, **base), 1).H[0].abs().mean()
           for m in ("isotropic", "aperture", "cos_q")}
    assert amp["isotropic"] < amp["cos_q"] < amp["aperture"] * 2
    assert float(amp["aperture"] / amp["isotropic"]) > 3  # 4 pi A / lambda^2 = 16 pi at broadside


def numpy_scattered_power_ratio(cfg: ScenarioConfig, n: int = 50_000, seed: int = 0) -> float:
    """E|NLoS|^2 / |LoS|^2 of the direct BS -> user link, by a numpy Monte Carlo of the paper's single-bounce rays
    (eqs. modelthz4-5): scatterers uniform (in area) in the annulus d/2 <= r <= d around the link midpoint, each
    ray's amplitude |gamma_TE(theta_i)| rho(theta_i) c / (4 pi f (d1 + d2)) e^{-kappa (d1 + d2) / 2} with the
    specular incidence cos theta_i = sqrt((1 - u_dep . u_arr) / 2); the rays' phases are uniform (d1 + d2 spans
    many wavelengths), so the powers of the num_scatterers rays add."""
    lay = scenario_layout(cfg)
    tx, rx = lay.bs_position.numpy(), lay.user_centre.numpy()
    rng = np.random.default_rng(seed)
    d, mid = np.linalg.norm(rx - tx), (tx + rx) / 2
    r, a = 0.5 * d * np.sqrt(1 + 3 * rng.random(n)), 2 * np.pi * rng.random(n)
    sc = mid + np.stack([r * np.cos(a), r * np.sin(a), 0 * r], -1)
    l1, l2 = sc - tx, rx - sc
    d1, d2 = np.linalg.norm(l1, axis=-1), np.linalg.norm(l2, axis=-1)
    cos = np.sqrt(np.clip((1 - ((l1 / d1[:, None]) * (l2 / d2[:, None])).sum(-1)) / 2, 0, 1))
    root = np.sqrt(complex(cfg.scatterer_refractive_index, -cfg.scatterer_extinction) ** 2 - (1 - cos ** 2))
    f, kappa = cfg.frequency_hz, molecular_absorption(cfg.frequency_hz)
    rho = np.exp(-8 * np.pi ** 2 * f ** 2 * cfg.scatterer_roughness_m ** 2 * cos ** 2 / C0 ** 2)
    amp = np.abs((cos - root) / (cos + root)) * rho * C0 / (4 * np.pi * f * (d1 + d2)) * np.exp(-0.5 * kappa * (d1 + d2))
    beta = C0 / (4 * np.pi * f * d) * np.exp(-0.5 * kappa * d)
    return float(cfg.num_scatterers * (amp ** 2).mean() / beta ** 2)


def test_multiray_adds_weaker_scattered_rays():
    cfg = small(num_hops=1, users=2, small_scale="multiray", num_scatterers=4, dtype="complex128", user_spread_m=0.0)
    los = sample_channels(dataclasses.replace(cfg, num_scatterers=0), 200, generator=make_generator(0))
    ray = sample_channels(cfg, 200, generator=make_generator(0))
    for with_rays, los_only in ((ray.H[0], los.H[0]), (ray.g, los.g)):
        scattered_db = 10 * math.log10(float((with_rays - los_only).abs().square().mean()
                                             / los_only.abs().square().mean()))
        assert -20 < scattered_db < -2  # 4 rays, each loses Fresnel/roughness and travels further
    # the direct link against the numpy twin of the ray model (-5.9 dB here): 200 x 2 independent scatterer sets
    # of 4 rays, relative std of the sample mean ~5-8 % (|sum of 4 random-phase rays|^2 fluctuates by ~100 % per
    # set), so +-1 dB (26 %) is > 3 sigma; a ray spread over d1 d2 instead of d1 + d2 is -14 dB off
    measured = float((ray.w - los.w).abs().square().mean() / los.w.abs().square().mean())
    assert 10 * math.log10(measured) == pytest.approx(10 * math.log10(numpy_scattered_power_ratio(cfg)), abs=1.0)
    # rays of different samples differ (scatterers are drawn per sample)
    assert not torch.allclose(ray.H[0][0], ray.H[0][1])


@pytest.mark.parametrize(
    "field, value",
    [("ris_elements", 0), ("ris_rows", 5), ("num_hops", -1), ("users", 0), ("antennas", 0), ("tx_power_w", -1.0),
     ("bandwidth_hz", -1.0), ("distance_m", -2.0), ("element_model", "dipole"), ("placement", "grid"),
     ("small_scale", "raytrace"), ("wavefront", "cylindrical"), ("blockage_probability", 1.5), ("kind", "magic"),
     ("rician_k_g", -1.0), ("dtype", "float32"), ("user_positions", "never"), ("ris_facing", "away")],
)
def test_validation_names_the_parameter(field, value):
    cfg = dataclasses.replace(small(ris_elements=16), **{field: value})
    with pytest.raises(ValueError, match=field):
        sample_channels(cfg, 2)
    with pytest.raises(ValueError, match=field):
        validate_scenario(cfg)


def test_validation_absorption_and_batch():
    cfg = small()
    cfg.absorption.model = "hitran"
    with pytest.raises(ValueError, match="absorption.model"):
        sample_channels(cfg, 1)
    with pytest.raises(ValueError, match="frequency_hz"):
        sample_channels(small(frequency_hz=60e9), 1)
    with pytest.raises(ValueError, match="batch_size"):
        sample_channels(small(), 0)


@pytest.mark.parametrize("preset", ["paper", "iid", "paper_aperture", "paper_blocked", "paper_multiray"])
def test_yaml_presets_compose(tmp_path, preset):
    from hydra import compose, initialize_config_dir

    (tmp_path / "main.yaml").write_text(
        "defaults:\n  - scenario: paper\n  - _self_\n"
        "hop: 1\nusers: 2\nantennas: 4\nris_elements: 32\ntx_power_w: 5.0\nrician_k: 10.0\ndistance: 8.0\n"
        f"hydra:\n  searchpath:\n    - file://{CONF}\n"
    )
    with initialize_config_dir(str(tmp_path), version_base=None):
        cfg = compose("main", overrides=[f"scenario={preset}", "hop=2"])
    assert (CONF / "scenario" / f"{preset}.yaml").read_text().startswith("#")
    sc = as_scenario_config(cfg.scenario)
    assert sc.name == preset and sc.num_hops == 2 and sc.users == 2 and sc.antennas == 4 and sc.ris_elements == 32
    if preset != "iid":
        assert sc.tx_power_w == 5.0 and sc.rician_k_h == sc.rician_k_g == sc.rician_k_w == 10.0
        assert sc.distance_m == 8.0 and sc.frequency_hz == 120e9 and sc.bandwidth_hz == 12e9
        assert sc.element_spacing_wl == 2.0 and sc.placement == "chain"
    ch = sample_channels(cfg.scenario, 2, generator=make_generator(0))
    assert ch.w.shape == (2, 2, 4) and len(ch.H) == 2
    expected = {"paper_aperture": "aperture", "paper": "isotropic"}
    if preset in expected:
        assert sc.element_model == expected[preset]


def test_plot_scenario(tmp_path):
    pytest.importorskip("matplotlib")
    from ris_thz.channel.plot import plot_scenario
    from ris_thz.experiments.scenario_plot import main

    path = plot_scenario(ScenarioConfig(num_hops=2), tmp_path / "a.png", seed=1)
    assert path.stat().st_size > 5000
    out = main(["--hop", "3", "--placement", "random_disk", "--users", "6", "--out", str(tmp_path / "b.png")])
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
