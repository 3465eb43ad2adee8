"""Reference values of the THz propagation formulas (notes: /work/shared/notes/physics-reference.md)."""

import math

import pytest
import torch

from ris_thz.channel import (
    ELEMENT_MODELS,
    absorption_loss,
    element_gain,
    free_space_path_loss_db,
    fresnel_reflection_te,
    kappa_to_db_per_km,
    link_amplitude,
    link_geometry,
    los_gain,
    molecular_absorption,
    noise_power_w,
    rayleigh_roughness,
    saturation_vapour_pressure_hpa,
    spreading_loss,
    upa_positions,
    water_vapour_density_g_m3,
    wavelength,
)


@pytest.mark.parametrize("frequency_hz, db_per_km", [(120e9, 1.759), (340e9, 6.444)])
def test_kokkoniemi_reference(frequency_hz, db_per_km):
    kappa = molecular_absorption(frequency_hz)  # T = 296 K, RH = 50 %, p = 1013.25 hPa
    assert isinstance(kappa, float)
    assert kappa_to_db_per_km(kappa) == pytest.approx(db_per_km, rel=0.01)


def test_kokkoniemi_kappa_and_tensor_io():
    assert molecular_absorption(120e9) == pytest.approx(4.050e-4, rel=0.01)
    f = torch.tensor([120e9, 340e9], dtype=torch.float32)
    kappa = molecular_absorption(f)
    assert isinstance(kappa, torch.Tensor) and kappa.shape == (2,) and kappa.dtype == torch.float32
    assert kappa[1] > kappa[0]
    # 183 GHz water line: strong peak (a mistyped B2 = 0.0098 makes it ~40x stronger, 0.0998 is right)
    peak = kappa_to_db_per_km(molecular_absorption(183.3e9))
    assert 20 < peak < 60


def test_itu_p676_reference():
    pytest.importorskip("itur")
    # 15 C, 7.5 g/m^3, total 1013.25 hPa (dry part 1003.28 hPa) -> 1.505 dB/km
    t = 288.15
    e = 7.5 * t / 216.7
    rh = 100 * e / saturation_vapour_pressure_hpa(t, 1013.25)
    assert water_vapour_density_g_m3(t, rh, 1013.25) == pytest.approx(7.5)
    kappa = molecular_absorption(120e9, model="itu_p676", temperature_k=t, relative_humidity=rh)
    assert kappa_to_db_per_km(kappa) == pytest.approx(1.505, rel=0.01)


def test_absorption_model_errors():
    with pytest.raises(ValueError, match="frequency_hz.*100-450 GHz"):
        molecular_absorption(60e9)
    with pytest.raises(ValueError, match="frequency_hz"):
        molecular_absorption(torch.tensor([120e9, 500e9]))
    assert molecular_absorption(60e9, allow_extrapolation=True) > 0
    with pytest.raises(ValueError, match="model.*kokkoniemi"):
        molecular_absorption(120e9, model="hitran")
    with pytest.raises(ValueError, match="relative_humidity"):
        molecular_absorption(120e9, relative_humidity=120)
    assert molecular_absorption(10e12, model="none") == 0.0


def test_fspl_and_losses():
    assert free_space_path_loss_db(0.12e12, 10.0) == pytest.approx(94.03, abs=0.01)
    assert free_space_path_loss_db(0.12e12, 1.0) == pytest.approx(74.03, abs=0.01)
    lam = wavelength(120e9)
    assert lam == pytest.approx(2.498e-3, rel=1e-3)
    assert spreading_loss(120e9, 10.0) == pytest.approx(lam / (4 * math.pi * 10.0))
    kappa = molecular_absorption(120e9)
    # 20 m of air at 120 GHz costs ~0.035 dB
    assert -20 * math.log10(absorption_loss(kappa, 20.0)) == pytest.approx(1.759 * 0.02, rel=0.01)
    d = torch.tensor([1.0, 10.0], dtype=torch.float64)
    assert torch.allclose(los_gain(120e9, d, kappa), spreading_loss(120e9, d) * absorption_loss(kappa, d))


def test_noise_power():
    # -174 dBm/Hz + 10 log10(12 GHz) = -73.2 dBm
    assert 10 * math.log10(noise_power_w(12e9) * 1e3) == pytest.approx(-73.21, abs=0.01)
    assert noise_power_w(12e9, noise_figure_db=10.0) == pytest.approx(10 * noise_power_w(12e9))
    with pytest.raises(ValueError, match="bandwidth_hz"):
        noise_power_w(-1.0)


def _ris_link_budget_db(model: str, theta_deg: float) -> float:
    """Aligned-phase gain of an 8 x 16 RIS at 2 lambda, 10 m + 10 m, incidence/departure at theta_deg."""
    f = 120e9
    lam = wavelength(f)
    kappa = molecular_absorption(f)
    normal = torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64)
    ris = upa_positions(8, 16, 2 * lam, torch.zeros(3, dtype=torch.float64), normal)
    th = math.radians(theta_deg)
    tx = torch.tensor([[10 * math.cos(th), 10 * math.sin(th), 0.0]], dtype=torch.float64)
    rx = torch.tensor([[10 * math.cos(th), -10 * math.sin(th), 0.0]], dtype=torch.float64)
    kw = dict(frequency_hz=f, kappa_per_m=kappa, element_model=model, spacing_wl=2.0, cos_q_exponent=3.0)
    a_in = link_amplitude(link_geometry(tx, ris, rx_normal=normal), **kw)[:, 0]
    a_out = link_amplitude(link_geometry(ris, rx, tx_normal=normal), **kw)[0]
    return 10 * math.log10(float((a_in * a_out).sum()) ** 2)  # phases aligned: amplitudes add


@pytest.mark.parametrize("model, notes_db", [("isotropic", -145.9), ("cos_q", -120.5), ("aperture", -112.1)])
def test_ris_element_model_link_budgets(model, notes_db):
    # The notes' values are reproduced with 12 degree incidence and departure angles (within 0.1 dB).
    assert _ris_link_budget_db(model, 12.0) == pytest.approx(notes_db, abs=0.1)


def test_ris_element_model_broadside_closed_forms():
    iso = _ris_link_budget_db("isotropic", 0.0)
    lam = wavelength(120e9)
    # beta = lambda / (4 pi d) e^{-kappa d / 2} typed by hand: lambda = c / f, kappa from the published 1.759 dB/km
    # (Kokkoniemi et al. 2021 at 296 K, 50 % RH; 1 % of it moves this gain by 0.0007 dB)
    kappa = 1.759 * math.log(10) / 1e4
    beta = 299_792_458.0 / 120e9 / (4 * math.pi * 10.0) * math.exp(-0.5 * kappa * 10.0)
    assert iso == pytest.approx(10 * math.log10(128**2 * beta**4), abs=2e-3)  # N^2 beta_1^2 beta_2^2
    # aperture: (4 pi A / lambda^2)^2 = (16 pi)^2 -> +34.03 dB; Tang cos^3: 8 * 16 pi -> +26.04 dB
    assert _ris_link_budget_db("aperture", 0.0) - iso == pytest.approx(20 * math.log10(16 * math.pi), abs=1e-3)
    assert _ris_link_budget_db("cos_q", 0.0) - iso == pytest.approx(10 * math.log10(8 * 16 * math.pi), abs=1e-3)
    assert lam > 0


def test_element_gain_pattern():
    cos = torch.tensor([1.0, 0.5, -0.2], dtype=torch.float64)
    assert torch.equal(element_gain("isotropic", cos, side="rx", spacing_wl=2.0), torch.ones(3, dtype=torch.float64))
    ap = element_gain("aperture", cos, side="tx", spacing_wl=0.5)
    assert torch.allclose(ap, math.pi * cos.clamp_min(0))  # 4 pi (lambda/2)^2 / lambda^2 = pi
    tx = element_gain("cos_q", cos, side="tx", spacing_wl=2.0, cos_q_exponent=3.0)
    assert torch.allclose(tx, 8 * cos.clamp_min(0) ** 3)
    # the cos^q transmit gain integrates to 4 pi over the front hemisphere (it is a directivity)
    theta = torch.linspace(0, math.pi / 2, 20001, dtype=torch.float64)
    g = element_gain("cos_q", theta.cos(), side="tx", spacing_wl=2.0, cos_q_exponent=3.0)
    integral = torch.trapezoid(g * 2 * math.pi * theta.sin(), theta)
    assert float(integral) == pytest.approx(4 * math.pi, rel=1e-6)
    with pytest.raises(ValueError, match="element_model"):
        element_gain("dipole", cos, side="rx", spacing_wl=2.0)
    assert set(ELEMENT_MODELS) == {"isotropic", "aperture", "cos_q"}


def test_fresnel_and_roughness():
    n = complex(2.24, -0.025)
    normal = fresnel_reflection_te(torch.tensor([1.0]), n)
    assert complex(normal) == pytest.approx((1 - n) / (1 + n))
    grazing = fresnel_reflection_te(torch.tensor([0.0]), n)
    assert complex(grazing) == pytest.approx(-1.0)
    # rho = exp(-8 pi^2 f^2 sigma^2 cos^2 / c^2): 0.05 mm at 120 GHz, normal incidence
    rho = rayleigh_roughness(120e9, 0.05e-3, torch.tensor([1.0], dtype=torch.float64))
    expected = math.exp(-8 * math.pi**2 * (0.05e-3 / wavelength(120e9)) ** 2)
    assert float(rho) == pytest.approx(expected, rel=1e-9)
    assert float(rayleigh_roughness(120e9, 0.05e-3, torch.tensor([0.0]))) == 1.0
