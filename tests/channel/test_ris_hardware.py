"""RIS element hardware: b-bit phases and the practical phase-dependent amplitude, end to end.

References: Wu & Zhang, IEEE TCOM 2020 (b-bit uniform quantisation loses sinc^2(pi / 2^b) of the single-user SNR
for large N: -3.92 / -0.91 / -0.22 dB for b = 1 / 2 / 3); Abeywickrama, Zhang, Wu, Yuen, IEEE TCOM 2020
(beta(psi) = (1 - beta_min) ((sin(psi - phi) + 1) / 2)^alpha + beta_min).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import torch

from ris_thz.beamforming import solve
from ris_thz.beamforming.phases import (best_candidate_step, element_sweep, factored_element_sweep,
                                        quadratic_value, wmmse_phase_quadratic)
from ris_thz.beamforming.wmmse import mmse_receivers_and_weights
from ris_thz.channel import Channels
from ris_thz.channel.random import make_generator
from ris_thz.channel.ris_hardware import IDEAL, RISHardware, hardware_from_scenario
from ris_thz.system import (cascaded_channel, element_candidates, feasible_phases, phase_levels,
                            practical_amplitude, project_unit_modulus, quantise_phase, sum_rate)

torch.set_num_threads(1)
PRACTICAL = dict(beta_min=0.2, phi=0.43 * math.pi, alpha=1.6)


def crandn(*shape, gen, dtype=torch.complex64):
    return torch.randn(*shape, generator=gen, dtype=dtype)


def on_grid(theta: torch.Tensor, hw: RISHardware) -> bool:
    """Every entry is exactly one of the hardware's coefficients (2^b levels times their amplitudes)."""
    cand = element_candidates(hw, theta.dtype, theta.device)
    return bool((theta.unsqueeze(-1) == cand).any(-1).all())


# ---- the models ----------------------------------------------------------------------------------------
@pytest.mark.parametrize("bits", [1, 2, 3, 5])
def test_quantiser_levels_and_nearest(bits):
    levels = phase_levels(bits)
    L = 2 ** bits
    assert levels.shape == (L,) and levels[0] == 1
    torch.testing.assert_close(levels.abs(), torch.ones(L), atol=1e-6, rtol=0)
    angles = torch.remainder(torch.angle(levels).double() + 1e-6, 2 * math.pi) - 1e-6  # [0, 2 pi), -pi -> pi
    torch.testing.assert_close(angles, 2 * math.pi * torch.arange(L, dtype=torch.float64) / L, atol=1e-6, rtol=0)
    theta = crandn(4000, gen=make_generator(bits))
    q = quantise_phase(theta, bits)
    assert bool((q.unsqueeze(-1) == levels).any(-1).all())  # exactly a level
    # brute force: the level closest to theta / |theta| in Euclidean distance
    brute = levels[(project_unit_modulus(theta).unsqueeze(-1) - levels).abs().argmin(-1)]
    torch.testing.assert_close(q, brute, atol=0, rtol=0)
    # angular error within half a step
    assert float(torch.angle(theta / q).abs().max()) <= math.pi / L + 1e-5


def test_quantiser_zero_bits_and_zeros():
    theta = crandn(64, gen=make_generator(0))
    theta[3] = 0
    assert torch.equal(quantise_phase(theta, 0), project_unit_modulus(theta))
    assert quantise_phase(theta, 2)[3] == 1  # zero -> arg 0 -> level 0, as the projection maps it to 1


def test_practical_amplitude_reference_points():
    bmin, phi, alpha = PRACTICAL["beta_min"], PRACTICAL["phi"], PRACTICAL["alpha"]
    psi = torch.linspace(-math.pi, math.pi, 20001, dtype=torch.float64)
    beta = practical_amplitude(psi, **PRACTICAL)
    assert float(beta.min()) >= bmin - 1e-12 and float(beta.max()) <= 1 + 1e-12
    # the minimum beta_min at psi = phi - pi / 2, the maximum 1 at psi = phi + pi / 2 (Abeywickrama et al.)
    at = lambda x: float(practical_amplitude(torch.tensor(x, dtype=torch.float64), **PRACTICAL))  # noqa: E731
    assert at(phi - math.pi / 2) == pytest.approx(bmin, abs=1e-12)
    assert at(phi + math.pi / 2) == pytest.approx(1.0, abs=1e-12)
    assert float(psi[beta.argmin()]) == pytest.approx(phi - math.pi / 2, abs=1e-3)
    # at psi = phi the bracket is 1/2: beta = (1 - beta_min) 2^-alpha + beta_min
    assert at(phi) == pytest.approx((1 - bmin) * 2 ** -alpha + bmin, abs=1e-12)
    # alpha = 0 or beta_min = 1: the ideal element
    torch.testing.assert_close(practical_amplitude(psi, bmin, phi, 0.0), torch.ones_like(psi))
    torch.testing.assert_close(practical_amplitude(psi, 1.0, phi, alpha), torch.ones_like(psi))


def test_default_hardware_is_the_unit_modulus_projection_bit_for_bit():
    theta = crandn(8, 33, gen=make_generator(1))
    theta[0, :3] = 0
    ref = project_unit_modulus(theta)
    for hw in (None, IDEAL, RISHardware()):
        assert torch.equal(feasible_phases(theta, hw), ref)
        assert torch.equal(feasible_phases(theta, hw, straight_through=True), ref)
    assert element_candidates(IDEAL) is None


def paper_beta(psi, beta_min=0.2, phi=0.43 * math.pi, alpha=1.6):
    """beta(psi) = (1 - beta_min) ((sin(psi - phi) + 1) / 2)^alpha + beta_min, typed from Abeywickrama et al.,
    IEEE TCOM 2020, eq. (5) (numpy, independent of ris_thz.system.practical_amplitude)."""
    return (1 - beta_min) * ((np.sin(psi - phi) + 1) / 2) ** alpha + beta_min


def numpy_realised(theta: np.ndarray, bits: int, practical: bool, **params) -> np.ndarray:
    """The coefficient an element realises: psi = 2 pi m / 2^b with m the nearest level to arg(theta) (b > 0; psi =
    arg theta for b = 0), times beta(psi) for the practical element."""
    psi = np.angle(theta)
    if bits:
        L = 2 ** bits
        psi = 2 * np.pi * (np.round(psi * L / (2 * np.pi)) % L) / L
    return (paper_beta(psi, **params) if practical else 1.0) * np.exp(1j * psi)


@pytest.mark.parametrize("hw", [RISHardware(phase_bits=2), RISHardware(amplitude="practical"),
                                RISHardware(phase_bits=3, amplitude="practical"),
                                RISHardware(phase_bits=1, amplitude="practical", beta_min=0.5, phi_rad=0.1,
                                            alpha=3.0)])
def test_feasible_phases_realised_coefficient(hw):
    theta = crandn(5, 40, gen=make_generator(2), dtype=torch.complex128) * 3.0
    c = feasible_phases(theta, hw)
    want = numpy_realised(theta.numpy(), hw.phase_bits, hw.amplitude == "practical", beta_min=hw.beta_min,
                          phi=hw.phi_rad, alpha=hw.alpha)
    np.testing.assert_allclose(c.numpy(), want, rtol=0, atol=1e-12)
    # idempotent, only arg(theta) counts (exactly on a b-bit grid; to rounding for continuous phases)
    torch.testing.assert_close(feasible_phases(c, hw), c, atol=0 if hw.phase_bits else 1e-12, rtol=0)


def test_hardware_config_validation_names_the_key():
    with pytest.raises(ValueError, match=r"^phase_bits: must be an integer in \[0, 8\]"):
        RISHardware(phase_bits=9)
    with pytest.raises(ValueError, match=r"^phase_bits:"):
        RISHardware(phase_bits=1.5)
    with pytest.raises(ValueError, match=r"^ris_amplitude: expected one of \['ideal', 'practical'\]"):
        RISHardware(amplitude="lossy")
    with pytest.raises(ValueError, match=r"^ris_beta_min: must be a number \[0, 1\]"):
        RISHardware(amplitude="practical", beta_min=1.5)
    with pytest.raises(ValueError, match=r"^ris_alpha: must be a number >= 0"):
        RISHardware(alpha=-1.0)


def test_config_keys_flow_into_channels_and_errors():
    from ris_thz.channel import sample_channels
    from ris_thz.channel.config import as_scenario_config
    from ris_thz.config import validate_train_config
    from ris_thz.experiments.runner import compose

    cfg = compose(["hop=1", "phase_bits=2", "ris_amplitude=practical", "scenario.ris_alpha=2.0"])
    sc = as_scenario_config(cfg.scenario)
    ch = sample_channels(sc, 2, generator=make_generator(0))
    assert ch.ris_hardware == RISHardware(phase_bits=2, amplitude="practical", alpha=2.0)
    assert ch[1].ris_hardware == ch.ris_hardware and ch.to("cpu").ris_hardware == ch.ris_hardware
    from ris_thz.channel.config import ScenarioConfig

    assert hardware_from_scenario(ScenarioConfig()) is IDEAL  # the defaults: the paper's element
    iid = sample_channels(ScenarioConfig(kind="iid", num_hops=1, phase_bits=1), 2, generator=make_generator(0))
    assert iid.ris_hardware.phase_bits == 1  # the hardware acts for kind=iid too
    for bad, message in ((["phase_bits=9"], r"^phase_bits: must be an integer in \[0, 8\]"),
                         (["ris_amplitude=lossy"], r"^ris_amplitude: expected one of"),
                         (["scenario.ris_beta_min=2.0"], r"^scenario.ris_beta_min: must be a number \[0, 1\]")):
        with pytest.raises(ValueError, match=message):
            validate_train_config(compose(bad))


# ---- reference: the b-bit SNR loss (Wu & Zhang 2020) ----------------------------------------------------
def single_user_los(N: int, B: int, seed: int, hw: RISHardware) -> Channels:
    """One user, one BS antenna, one RIS of N unit-gain LoS elements with uniform cascaded phases, no direct
    link: the setting of the asymptotic result (the optimal continuous phases are uniform modulo a level step)."""
    gen = make_generator(seed)
    ang = lambda *s: torch.polar(torch.ones(*s), 2 * math.pi * torch.rand(*s, generator=gen))  # noqa: E731
    return Channels(H=[ang(B, N, 1)], g=ang(B, 1, N), w=torch.zeros(B, 1, 1, dtype=torch.complex64),
                    noise_power=1.0, ris_hardware=hw)


@pytest.mark.parametrize("bits,ref_db", [(1, -3.92), (2, -0.91), (3, -0.22)])
def test_bbit_snr_loss_matches_sinc_squared(bits, ref_db):
    """10 log10 of the SNR ratio b-bit / continuous of single-user alignment (``solve("align")``) at N = 4096 vs
    10 log10 sinc^2(pi / 2^b). Tolerance 0.1 dB: the Monte-Carlo error of the mean of cos(eps) over N = 4096
    elements and 8 channels is ~0.02 dB (std(cos eps) <= 0.31), and the finite-N bias is O(1/N)."""
    closed = 20 * math.log10(math.sin(math.pi / 2 ** bits) / (math.pi / 2 ** bits))
    assert closed == pytest.approx(ref_db, abs=0.01)  # the published numbers are this formula's
    snr = {}
    for b in (0, bits):
        ch = single_user_los(4096, 8, 5, RISHardware(phase_bits=b))
        bf = solve("align", ch, power=1.0, rounds=2)
        h = cascaded_channel(ch.H, ch.g, ch.w, bf.phases)
        snr[b] = h.abs().square().sum((-2, -1))
        if b:
            assert on_grid(bf.phases[0], ch.ris_hardware)
    loss_db = float(10 * torch.log10(snr[bits].mean() / snr[0].mean()))
    assert loss_db == pytest.approx(closed, abs=0.1)


def test_three_bits_cost_under_quarter_db_with_ao():
    """>= 3 bits costs < 0.25 dB (Dong et al. 2022): AO on a 4-user LoS-like channel, rate-to-SNR at low SNR."""
    gen = make_generator(7)
    B, N, M, K = 4, 64, 4, 2
    H = torch.polar(torch.ones(B, N, M), 2 * math.pi * torch.rand(B, N, M, generator=gen))
    g = torch.polar(torch.ones(B, K, N), 2 * math.pi * torch.rand(B, K, N, generator=gen))
    rates = {}
    for b in (0, 3):
        ch = Channels(H=[H], g=g, w=torch.zeros(B, K, M, dtype=torch.complex64), noise_power=1.0,
                      ris_hardware=RISHardware(phase_bits=b))
        rates[b] = solve("ao", ch, power=1e-4, restarts=2, max_iters=30).sum_rate.mean()
    assert float(10 * torch.log10(rates[0] / rates[3])) < 0.25  # low SNR: rate ~ SNR / ln 2


# ---- AO's discrete element step -------------------------------------------------------------------------
def small_quadratic(B=3, N=5, K=2, M=3, seed=0):
    gen = make_generator(seed)
    R, L, w = crandn(B, N, M, gen=gen), crandn(B, K, N, gen=gen), crandn(B, K, M, gen=gen) * 0.3
    F = crandn(B, M, K, gen=gen)
    theta = project_unit_modulus(crandn(B, N, gen=gen))
    return R, L, w, F, theta


@pytest.mark.parametrize("hw", [RISHardware(phase_bits=1), RISHardware(phase_bits=2, amplitude="practical"),
                                RISHardware(amplitude="practical")])
def test_element_step_is_the_brute_force_minimiser(hw):
    """best_candidate_step == exhaustive search of the full quadratic over one element's coefficients."""
    R, L, w, F, theta = small_quadratic()
    theta = feasible_phases(theta, hw)
    h = (L * theta.unsqueeze(-2)) @ R + w
    u, omega, _ = mmse_receivers_and_weights(h, F, 1.0, 1.0)
    A, b = wmmse_phase_quadratic(R, L, w, F, u, omega)
    n = 2
    s = (A[:, n, :] * theta).sum(-1) - A[:, n, n] * theta[:, n]
    q = b[:, n] - s
    step = best_candidate_step(q, A[:, n, n].real, element_candidates(hw), theta[:, n], hw)
    # the candidate set: the levels (x beta), the current value and, for continuous phase, beta(arg q) e^{j arg q}
    cand = torch.cat([element_candidates(hw).expand(theta.shape[0], -1), theta[:, n:n + 1]]
                     + ([] if hw.phase_bits else [feasible_phases(q, hw).unsqueeze(-1)]), -1)  # [B, L']
    trial = theta.unsqueeze(1).repeat(1, cand.shape[1], 1)  # [B, L', N]
    trial[:, :, n] = cand
    values = torch.stack([quadratic_value(trial[:, l], A, b) for l in range(cand.shape[1])], -1)
    got = quadratic_value(torch.where(torch.arange(theta.shape[1]) == n, step.unsqueeze(-1), theta), A, b)
    torch.testing.assert_close(got, values.min(-1).values, atol=1e-3, rtol=1e-5)  # the full quadratic's minimum
    assert bool((got <= quadratic_value(theta, A, b) + 1e-3).all())


@pytest.mark.parametrize("hw", [RISHardware(phase_bits=2), RISHardware(phase_bits=1, amplitude="practical")])
def test_discrete_sweep_monotone_and_factored_twin(hw):
    R, L, w, F, theta = small_quadratic(N=6, seed=3)
    theta = feasible_phases(theta, hw)
    h = (L * theta.unsqueeze(-2)) @ R + w
    u, omega, _ = mmse_receivers_and_weights(h, F, 1.0, 1.0)
    A, b = wmmse_phase_quadratic(R, L, w, F, u, omega)
    values, t = [quadratic_value(theta, A, b)], theta
    for _ in range(3):
        t = element_sweep(t, A, b, 1, hardware=hw)
        values.append(quadratic_value(t, A, b))
        assert on_grid(t, hw)
    v = torch.stack(values)
    assert bool((v[1:] <= v[:-1] + 1e-4 * v.abs().max()).all())  # coordinate descent never goes up
    fact = factored_element_sweep(theta, h, R, L, F, u, omega, 3, hardware=hw)
    torch.testing.assert_close(fact, t, atol=1e-5, rtol=0)  # the O(KM) form gives the same iterates


def test_ao_discrete_history_monotone_and_bounded_by_exhaustive_search():
    """Tiny N = 4, b = 1 (16 phase vectors), one user: AO's result is on the grid, its history never decreases,
    it beats quantised alignment and never exceeds the exhaustive discrete optimum."""
    hw = RISHardware(phase_bits=1)
    gen = make_generator(11)
    B, N, M = 6, 4, 2
    ch = Channels(H=[crandn(B, N, M, gen=gen)], g=crandn(B, 1, N, gen=gen), w=crandn(B, 1, M, gen=gen) * 0.2,
                  noise_power=1.0, ris_hardware=hw)
    bf = solve("ao", ch, power=1.0, restarts=4)
    assert on_grid(bf.phases[0], hw)
    hist = bf.history
    assert bool((hist[1:] >= hist[:-1] - 1e-5).all())
    combos = torch.tensor(list(itertools.product([0, 1], repeat=N)))  # [16, N]
    theta = phase_levels(1)[combos]  # [16, N]
    h = cascaded_channel([ch.H[0].repeat_interleave(16, 0)], ch.g.repeat_interleave(16, 0),
                         ch.w.repeat_interleave(16, 0), [theta.repeat(B, 1)])
    best = torch.log2(1 + h.abs().square().sum((-2, -1))).view(B, 16).max(-1).values  # MRT is optimal for K = 1
    torch.testing.assert_close(bf.sum_rate, best, atol=1e-4, rtol=1e-4)  # N = 4: AO finds the discrete optimum
    al = solve("align", ch, power=1.0)
    assert bool((bf.sum_rate >= al.sum_rate - 1e-5).all())


# ---- solve(): outputs are what the RIS realises ---------------------------------------------------------
@pytest.fixture(scope="module")
def small_channels():
    gen = make_generator(4)
    B, M, K, Ns = 3, 4, 2, [8, 6]
    H = [crandn(B, Ns[0], M, gen=gen), crandn(B, Ns[1], Ns[0], gen=gen)]
    return Channels(H=H, g=crandn(B, K, Ns[1], gen=gen), w=crandn(B, K, M, gen=gen) * 0.1, noise_power=1.0)


@pytest.mark.parametrize("name,opts", [("zf_wf", {"phase_init": "random"}), ("wmmse", {}), ("random", {"tries": 8}),
                                       ("align", {}), ("ao", {"max_iters": 20}), ("rcg", {"max_iters": 30}),
                                       ("rcg_discrete", {"max_iters": 30})])
@pytest.mark.parametrize("hw", [RISHardware(phase_bits=2), RISHardware(phase_bits=1, amplitude="practical")])
def test_solver_outputs_on_the_hardware_grid_and_scored_with_it(small_channels, name, opts, hw):
    import dataclasses

    ch = dataclasses.replace(small_channels, ris_hardware=hw)
    bf = solve(name, ch, power=10.0, seed=0, **opts)
    for t in bf.phases:
        assert on_grid(t, hw)
    h = cascaded_channel(ch.H, ch.g, ch.w, bf.phases)
    torch.testing.assert_close(bf.sum_rate, sum_rate(h, bf.F, 1.0), atol=1e-5, rtol=1e-5)


def test_rcg_discrete_reaches_the_exhaustive_discrete_optimum():
    """N = 4, b = 1, one user (MRT optimal): rcg_discrete's rate is the best of the 16 phase vectors (brute force,
    scored by the closed form log2(1 + P ||h||^2 / sigma^2)); b = 2 with the practical amplitude (256 vectors of
    coefficients beta(psi) e^{j psi} typed from the paper): never above that optimum (the local search may stop
    below it: measured up to 0.13 bit/s/Hz on one of the 4 channels, under 5 % on average)."""
    gen = make_generator(12)
    B, N, M = 4, 4, 2
    H, g, w = crandn(B, N, M, gen=gen), crandn(B, 1, N, gen=gen), crandn(B, 1, M, gen=gen) * 0.3
    for hw in (RISHardware(phase_bits=1), RISHardware(phase_bits=2, amplitude="practical")):
        ch = Channels(H=[H], g=g, w=w, noise_power=1.0, ris_hardware=hw)
        bf = solve("rcg_discrete", ch, power=1.0, seed=0, restarts=4, max_iters=20)
        L = 2 ** hw.phase_bits
        coeff = torch.from_numpy(numpy_realised(np.exp(2j * np.pi * np.arange(L) / L), hw.phase_bits,
                                                hw.amplitude == "practical")).to(torch.complex64)
        theta = coeff[torch.tensor(list(itertools.product(range(L), repeat=N)))]  # [L^N, N]
        T = theta.shape[0]
        h = cascaded_channel([H.repeat_interleave(T, 0)], g.repeat_interleave(T, 0), w.repeat_interleave(T, 0),
                             [theta.repeat(B, 1)])
        best = torch.log2(1 + h.abs().square().sum((-2, -1))).view(B, T).max(-1).values
        if hw.amplitude == "ideal":
            torch.testing.assert_close(bf.sum_rate, best, atol=1e-4, rtol=1e-4)
        else:
            assert bool((bf.sum_rate <= best + 1e-4).all()) and float(bf.sum_rate.mean() / best.mean()) > 0.95


@pytest.mark.parametrize("n", [1, 2])
def test_rcg_practical_amplitude_reaches_the_grid_optimum(n):
    """Continuous phases with the practical amplitude, one user, one antenna, N = 1 or 2 elements plus a direct
    link: the sum rate log2(1 + |w + sum_n beta(psi_n) e^{j psi_n} c_n|^2) maximised over a 0.5-degree grid of
    (psi_1, psi_2) with beta typed from the paper. rcg (which ascends that objective with beta inside) must reach
    it within the grid's resolution (~1e-5 here): an objective with the wrong beta (phi and alpha swapped) stops
    1e-3 to 1e-2 below it."""
    gen = make_generator(5)
    B = 4
    H, g = crandn(B, n, 1, gen=gen, dtype=torch.complex128), crandn(B, 1, n, gen=gen, dtype=torch.complex128)
    w = crandn(B, 1, 1, gen=gen, dtype=torch.complex128) * 0.7
    ch = Channels(H=[H], g=g, w=w, noise_power=1.0, ris_hardware=RISHardware(amplitude="practical"))
    bf = solve("rcg", ch, power=1.0, seed=0, restarts=1, max_iters=100, precoder="joint")
    psi = np.linspace(-np.pi, np.pi, 721)[:-1]
    grids = np.meshgrid(*([psi] * n), indexing="ij")
    c = (g[:, 0, :] * H[:, :, 0]).numpy()  # [B, n] cascaded gain of each element
    best = []
    for b in range(B):
        h = w[b, 0, 0].item() + sum(paper_beta(p) * np.exp(1j * p) * c[b, i] for i, p in enumerate(grids))
        best.append(np.log2(1 + np.abs(h) ** 2).max())
    np.testing.assert_allclose(bf.sum_rate.numpy(), np.array(best), rtol=0, atol=1e-4)


# ---- the env and the learners ---------------------------------------------------------------------------
def make_env(hw: RISHardware, mode: str = "phases"):
    from ris_thz.envs.config import EnvConfig
    from ris_thz.envs.ris_env import PoolSource, RISEnv

    gen = make_generator(9)
    B, M, K, N = 4, 4, 2, 8
    ch = Channels(H=[crandn(B, N, M, gen=gen)], g=crandn(B, K, N, gen=gen), w=crandn(B, K, M, gen=gen) * 0.1,
                  noise_power=1.0, ris_hardware=hw)
    env = RISEnv(PoolSource(ch, 10.0, B), EnvConfig(action_mode=mode), batch_size=B, seed=0)
    return env


@pytest.mark.parametrize("mode", ["phases", "full"])
def test_env_realises_the_action_on_the_grid(mode):
    hw = RISHardware(phase_bits=2, amplitude="practical")
    env = make_env(hw, mode)
    assert env.ris_hardware == hw
    td = env.reset()
    td["action"] = torch.rand(4, env.action_dim, generator=make_generator(1)) * 2 - 1
    out = env.step(td)["next"]
    theta = torch.view_as_complex(out["prev_action", "theta_1"].contiguous())
    assert on_grid(theta, hw)
    F = torch.view_as_complex(out["prev_action", "F"].contiguous())
    h = cascaded_channel(env._H, env._g, env._w, [theta])
    torch.testing.assert_close(out["sum_rate"], sum_rate(h, F, env._noise), atol=1e-5, rtol=1e-5)
    assert env.channels().ris_hardware == hw


def test_straight_through_gradient_flows_through_the_quantiser():
    env = make_env(RISHardware(phase_bits=1))
    env.reset()
    a = (torch.rand(4, env.action_dim, generator=make_generator(2)) * 2 - 1).requires_grad_(True)
    F, theta, h = env.project(a, straight_through=True)
    sum_rate(h, F, env._noise).sum().backward()
    assert float(a.grad.norm()) > 0
    F2, theta2, _ = env.project(a.detach(), straight_through=False)
    assert torch.equal(theta[0].detach(), theta2[0])  # the same realised values
    b = a.detach().clone().requires_grad_(True)
    F, theta, h = env.project(b)
    assert not sum_rate(h, F, env._noise).requires_grad  # without it the quantiser blocks every gradient


def test_critic_free_trainer_uses_the_straight_through_estimator():
    from ris_thz.agents.exact import feasible_action, feasible_sum_rate

    env = make_env(RISHardware(phase_bits=2))
    env.reset()
    a = (torch.rand(4, env.action_dim, generator=make_generator(3)) * 2 - 1).requires_grad_(True)
    F, theta, h = feasible_action(env, a)
    assert on_grid(theta[0].detach(), env.ris_hardware)
    feasible_sum_rate(env, a).sum().backward()
    assert float(a.grad.norm()) > 0


# ---- fig_hardware: the sweep plot and its REPORT rows ------------------------------------------------------
def sweep_meta_rows(loss_db):
    """A fig_hardware-like figure dir's content: panel b (curves AO, b=1..inf) and panel NMSE (AO, 2 points)."""
    meta = {"scale": "smoke", "figure": {"name": "fig_hardware", "kind": "distance", "title": "t", "panels": [
        {"label": "bits", "x_key": "b"}, {"label": "csi", "x_key": "NMSE_dB"}]}}
    rows = []
    rates = {"inf": 2.0, **{str(b): 2.0 * 10 ** (loss_db(b) / 10) for b in (1, 2, 3)}}
    for x, rate in rates.items():
        rows += [{"panel": "bits", "curve": f"AO, b={x}", "method": "ao", "distance_m": 10.0, "channel": c,
                  "sum_rate": rate * (1 + 0.01 * c), "throughput_gbps": 12 * rate, "solve_time_ms": 1.0}
                 for c in range(3)]
    for x, rate in (("-30", 2.0), ("0", 1.0)):
        rows += [{"panel": "csi", "curve": f"AO, NMSE_dB={x}", "method": "ao", "distance_m": 10.0, "channel": c,
                  "sum_rate": rate, "throughput_gbps": 12 * rate, "solve_time_ms": 1.0} for c in range(3)]
    return meta, rows


def test_hardware_assessor_against_the_sinc_squared_reference(tmp_path):
    from ris_thz.experiments.plotting import plot_sweep, sweep_summary
    from ris_thz.experiments.report import assess_hardware, sinc2_db

    assert [round(sinc2_db(b), 2) for b in (1, 2, 3)] == [-3.92, -0.91, -0.22]
    meta, rows = sweep_meta_rows(sinc2_db)  # rates that lose exactly the reference
    fams = sweep_summary(meta, rows)
    assert [e["x"] for e in fams["bits"]["AO"]] == ["1", "2", "3", "inf"]  # inf sorts last
    claims = assess_hardware(meta, rows)
    assert [c["verdict"] for c in claims] == ["holds", "holds", "holds"]
    assert "AO: b=1: -3.92, b=2: -0.91, b=3: -0.22" in claims[0]["ours"]
    assert "-3.01 dB at NMSE_dB=0 vs -30" in claims[2]["ours"]
    meta, rows = sweep_meta_rows(lambda b: 4 * sinc2_db(b))  # 4x the reference: same sign, off by > 2x
    assert [c["verdict"] for c in assess_hardware(meta, rows)[:2]] == ["partly", "does not hold"]
    meta, rows = sweep_meta_rows(lambda b: -sinc2_db(b))  # quantisation that "gains": wrong sign
    assert assess_hardware(meta, rows)[0]["verdict"] == "does not hold"
    assert plot_sweep(meta, rows, tmp_path / "sweep.png").stat().st_size > 10_000


@pytest.mark.parametrize("hw", [RISHardware(phase_bits=2), RISHardware(amplitude="practical"),
                                RISHardware(phase_bits=1, amplitude="practical")])
def test_straight_through_gradient_is_that_of_the_continuous_map(hw):
    """d/dtheta of the straight-through output = the gradient of the continuous-phase map
    beta(arg theta) theta / |theta|, here by central finite differences of a numpy version of that map (beta typed
    from the paper): torch's gradient of a real L w.r.t. complex theta = x + jy is dL/dx + j dL/dy."""
    theta = crandn(3, 7, gen=make_generator(8), dtype=torch.complex128).requires_grad_(True)
    weight = crandn(3, 7, gen=make_generator(9), dtype=torch.complex128)
    (feasible_phases(theta, hw, straight_through=True) * weight).real.sum().backward()
    x, wt = theta.detach().numpy(), weight.numpy()
    practical = hw.amplitude == "practical"

    def loss(z):  # elementwise: the perturbation of every entry at once gives every partial derivative
        return ((paper_beta(np.angle(z)) if practical else 1.0) * z / np.abs(z) * wt).real

    eps = 1e-6
    fd = (loss(x + eps) - loss(x - eps)) / (2 * eps) + 1j * (loss(x + 1j * eps) - loss(x - 1j * eps)) / (2 * eps)
    np.testing.assert_allclose(theta.grad.numpy(), fd, rtol=1e-6, atol=1e-7)
