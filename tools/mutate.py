"""Mutation check of the physics modules (issue 29): ``make mutate`` (or ``python tools/mutate.py``).

A curated list of one-line physics mutations in ``ris_thz/channel/``, ``ris_thz/system.py`` and
``ris_thz/beamforming/`` (signs, factors of 2, sqrt vs square, the axis of a sum, off-by-half offsets, swapped
parameters, ...). Each one is applied to a temporary COPY of the tree (``ris_thz/``, ``tests/``, ``conf/``,
``pyproject.toml``; the checkout itself is never written), and only the test files relevant to it are run
there (``pytest -x``, the copy first on ``sys.path``). A mutation is *caught* when a test fails (or the run
times out), *survived* when every test passes. The unmutated copy is run first over the union of the test
files (a mutation score over a failing suite means nothing).

Usage: ``python tools/mutate.py [--only ID ...] [--list] [--no-baseline] [--timeout S]``. Exit status 0 when
every mutation is caught, 1 otherwise. Run it with OMP_NUM_THREADS=1 on a shared machine (the Makefile does).
The figure / plot / training tests of those files are deselected (``DESELECT``): they check no physics and are
the slow part. Takes several minutes (one pytest start per mutation).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
COPY = ("ris_thz", "tests", "conf")

CHANNEL = ["tests/channel/test_physics.py", "tests/channel/test_sampling.py", "tests/channel/test_geometry.py",
           "tests/channel/test_placement.py"]
WIDEBAND = ["tests/channel/test_wideband.py", "tests/envs/test_wideband_env.py"]
SYSTEM = ["tests/system/test_system.py"]
SOLVERS = ["tests/beamforming/test_solvers.py", "tests/beamforming/test_ao_speed.py", "tests/beamforming/test_alignment.py"]
HARDWARE = ["tests/channel/test_ris_hardware.py"]
CSI = ["tests/channel/test_csi.py"]
HUANG = ["tests/channel/test_iid_scenario.py"]
LEARNER = ["tests/agents/test_gnn_cell.py"]

# Not physics: figures, plots, config composition and the training smoke runs (the slow part of those files).
DESELECT = ("not fig_wideband_one_part and not verdict_ranges_and_plot and not smoke_training_run "
            "and not plot_scenario and not hardware_assessor and not train_and_evaluate_configs "
            "and not policy_env_on_a_wideband and not yaml_presets and not preset_composes "
            "and not config_short_key and not evaluate_app and not config_keys_flow")


@dataclass(frozen=True)
class Mutation:
    id: str
    path: str  # relative to the repository root
    old: str  # must occur exactly once in the file
    new: str
    tests: tuple[str, ...]
    what: str


def m(id, path, old, new, tests, what):  # noqa: D103 - a short constructor for the table below
    return Mutation(id, path, old, new, tuple(tests), what)


CH, SYS, BF, WB = "ris_thz/channel/", "ris_thz/system.py", "ris_thz/beamforming/", "ris_thz/channel/wideband.py"
MUTATIONS = [
    # ---- channel: large-scale gains ------------------------------------------------------------------------
    m("pathloss-4pi", CH + "pathloss.py", "SPEED_OF_LIGHT / (4.0 * math.pi * frequency_hz * distance_m)",
      "SPEED_OF_LIGHT / (2.0 * math.pi * frequency_hz * distance_m)", CHANNEL, "spreading c/(4 pi f d) -> c/(2 pi f d)"),
    m("absorption-half", CH + "pathloss.py", "_exp(-0.5 * kappa_per_m * distance_m)",
      "_exp(-1.0 * kappa_per_m * distance_m)", CHANNEL, "H_molec = e^{-kappa d / 2} -> e^{-kappa d}"),
    m("absorption-sign", CH + "pathloss.py", "_exp(-0.5 * kappa_per_m * distance_m)",
      "_exp(0.5 * kappa_per_m * distance_m)", CHANNEL, "absorption gains instead of losing"),
    m("aperture-area", CH + "pathloss.py", "aperture_gain = 4.0 * math.pi * spacing_wl**2",
      "aperture_gain = 4.0 * math.pi * spacing_wl", CHANNEL, "element area (s lambda)^2 -> s lambda^2"),
    m("cosq-directivity", CH + "pathloss.py", "return 2.0 * (cos_q_exponent + 1.0) * pattern",
      "return (cos_q_exponent + 1.0) * pattern", CHANNEL, "cos^q gain 2(q+1) -> q+1"),
    m("noise-figure-sign", CH + "pathloss.py", "10.0 * math.log10(bandwidth_hz) + noise_figure_db",
      "10.0 * math.log10(bandwidth_hz) - noise_figure_db", CHANNEL, "noise figure subtracted"),
    m("gain-sqrt", CH + "fading.py", "return amp if gain is None else amp * gain.sqrt()",
      "return amp if gain is None else amp * gain", CHANNEL, "amplitude x power gain instead of its sqrt"),
    m("rician-swap", CH + "fading.py",
      "return math.sqrt(k_factor / (k_factor + 1.0)), math.sqrt(1.0 / (k_factor + 1.0))",
      "return math.sqrt(1.0 / (k_factor + 1.0)), math.sqrt(k_factor / (k_factor + 1.0))", CHANNEL,
      "Rician LoS / NLoS weights swapped"),
    m("rician-nlos-var", CH + "fading.py", "out.mul_((nlos_w * math.sqrt(0.5)) * amp[..., None])",
      "out.mul_(nlos_w * amp[..., None])", CHANNEL, "NLoS CN(0, 1) drawn with variance 2"),
    m("carrier-phase-sign", CH + "fading.py", "angle = (-2 * math.pi) * (cycles - cycles.floor())",
      "angle = (2 * math.pi) * (cycles - cycles.floor())", CHANNEL + WIDEBAND, "e^{-j 2 pi d / lambda} -> e^{+j ...}"),
    m("kokkoniemi-B2", CH + "absorption.py", "(0.4241 * mu + 0.0998) ** 2,", "(0.4241 * mu + 0.0098) ** 2,",
      CHANNEL, "the B2 typo (183 GHz line ~40x too strong)"),
    m("kokkoniemi-wavenumber", CH + "absorption.py", "nu = frequency_hz / (100.0 * SPEED_OF_LIGHT)",
      "nu = frequency_hz / (10.0 * SPEED_OF_LIGHT)", CHANNEL, "wavenumber in 1/dm"),
    m("kokkoniemi-continuum", CH + "absorption.py", "kappa = mu / 0.0157 * (2e-4", "kappa = mu * 0.0157 * (2e-4",
      CHANNEL, "g(f) = mu / 0.0157 (...) -> mu * 0.0157 (...)"),
    m("humidity-percent", CH + "absorption.py", "return relative_humidity / 100.0 * saturation_vapour_pressure_hpa",
      "return relative_humidity / 10.0 * saturation_vapour_pressure_hpa", CHANNEL, "RH percent read as 1/10"),
    # ---- channel: geometry ---------------------------------------------------------------------------------
    m("planar-cos-rx-sign", CH + "geometry.py",
      "cos_rx = -(rx_normal[..., None, :] * u).sum(-1, keepdim=True)",
      "cos_rx = (rx_normal[..., None, :] * u).sum(-1, keepdim=True)", CHANNEL + WIDEBAND,
      "planar wavefront: receiving element's angle from its back side"),
    m("spherical-cos-rx-sign", CH + "geometry.py",
      "cos_rx = ((t * n).sum(-1)[..., None, :] - (r * n).sum(-1)[..., :, None]) / dist",
      "cos_rx = ((r * n).sum(-1)[..., :, None] - (t * n).sum(-1)[..., None, :]) / dist", CHANNEL + WIDEBAND,
      "spherical wavefront: receiving element's angle from its back side"),
    m("planar-phase-rx-sign", CH + "geometry.py",
      "phase = d0 + ((rx_pos - rx_centre) * u).sum(-1)[..., :, None]",
      "phase = d0 - ((rx_pos - rx_centre) * u).sum(-1)[..., :, None]", CHANNEL + WIDEBAND,
      "planar wavefront: receive-array phase progression reversed"),
    m("ula-centre-offset", CH + "geometry.py", "offsets = (torch.arange(num_elements, dtype=torch.float64) - "
      "(num_elements - 1) / 2) * spacing_m", "offsets = (torch.arange(num_elements, dtype=torch.float64) - "
      "num_elements / 2) * spacing_m", CHANNEL, "BS array centred half an element off"),
    m("upa-row-offset", CH + "geometry.py", "r = (torch.arange(rows, dtype=torch.float64) - (rows - 1) / 2) * spacing_m",
      "r = (torch.arange(rows, dtype=torch.float64) - rows / 2) * spacing_m", CHANNEL + WIDEBAND,
      "RIS rows centred half an element off"),
    # ---- channel: multi-ray --------------------------------------------------------------------------------
    m("roughness-8pi2", CH + "multiray.py", "torch.exp(-8 * math.pi**2 * frequency_hz**2",
      "torch.exp(-4 * math.pi**2 * frequency_hz**2", CHANNEL, "Rayleigh roughness 8 pi^2 -> 4 pi^2"),
    m("fresnel-inverted", CH + "multiray.py", "return (cos_i - root) / (cos_i + root)",
      "return (cos_i + root) / (cos_i - root)", CHANNEL, "Fresnel coefficient inverted"),
    m("bounce-angle-sign", CH + "multiray.py", "cos_inc = ((1 - (u_dep * u_arr).sum(-1)) / 2)",
      "cos_inc = ((1 + (u_dep * u_arr).sum(-1)) / 2)", CHANNEL, "specular incidence angle's complement"),
    m("ray-unfolded-length", CH + "multiray.py", "alpha = alpha * los_gain(frequency_hz, d1 + d2, kappa_per_m)",
      "alpha = alpha * los_gain(frequency_hz, d1 * d2, kappa_per_m)", CHANNEL, "ray spreading over d1 d2, not d1 + d2"),
    # ---- channel: wideband ---------------------------------------------------------------------------------
    m("nlos-excess-delay-sign", WB, "per_f(offsets / SPEED_OF_LIGHT, nd)", "per_f(-offsets / SPEED_OF_LIGHT, nd)",
      WIDEBAND, "NLoS excess-delay phase e^{-j 2 pi (f - f_c) d / c} -> e^{+j ...}"),
    m("subcarrier-off-by-half", WB, "return float(frequency_hz) + (s - (S - 1) / 2) * (float(bandwidth_hz) / S)",
      "return float(frequency_hz) + (s - S / 2) * (float(bandwidth_hz) / S)", WIDEBAND,
      "subcarrier grid shifted half a sub-band"),
    m("element-size-scaling", WB, "spacing_wl = cfg.element_spacing_wl * freqs / f_c",
      "spacing_wl = cfg.element_spacing_wl * f_c / freqs", WIDEBAND, "element size in wavelengths scaled f_c / f"),
    m("tap-decay", WB, "else torch.exp(-tau / delay_spread_s)", "else torch.exp(-2 * tau / delay_spread_s)",
      WIDEBAND, "power delay profile decays twice as fast"),
    m("tap-amplitude-sqrt", WB, "return p.sqrt().to(torch.complex128) * torch.exp(", "return p.to(torch.complex128) * torch.exp(",
      WIDEBAND, "tap amplitudes p_l instead of sqrt(p_l)"),
    m("tap-delay-sign", WB, "torch.exp(-2j * math.pi * frequency_offsets_hz[:, None] * tau[None, :])",
      "torch.exp(2j * math.pi * frequency_offsets_hz[:, None] * tau[None, :])", WIDEBAND,
      "tap delays advance instead of delay"),
    m("wideband-extra-loss-db", WB, "loss = 10.0 ** (-float(cfg.extra_loss_db) / 20.0)",
      "loss = 10.0 ** (-float(cfg.extra_loss_db) / 10.0)", WIDEBAND, "extra_loss_db as a power on the amplitude"),
    m("wideband-blockage-db", WB, "w = w * 10.0 ** (-cfg.direct_blockage_db / 20.0)",
      "w = w * 10.0 ** (-cfg.direct_blockage_db / 10.0)", WIDEBAND, "direct_blockage_db as a power on the amplitude"),
    m("narrowband-extra-loss-db", CH + "scenario.py", "return channel * 10.0 ** (-float(loss_db) / 20.0)",
      "return channel * 10.0 ** (-float(loss_db) / 10.0)", CHANNEL, "extra_loss_db as a power on the amplitude"),
    # ---- channel: CSI --------------------------------------------------------------------------------------
    m("csi-variance-sqrt", CH + "csi.py", "return x + variance.sqrt().to(real_dtype(x.dtype)) * noise",
      "return x + variance.to(real_dtype(x.dtype)) * noise", CSI, "error std = variance"),
    m("csi-cascaded-power", CH + "csi.py", "u = H_i.abs().square() @ u", "u = H_i.abs() @ u", CSI,
      "cascaded power through |H| instead of |H|^2"),
    m("csi-g-per-user", CH + "csi.py", "g_est = gaussian_link_estimate(channels.g, nmse, -1, generator) if H",
      "g_est = gaussian_link_estimate(channels.g, nmse, (-2, -1), generator) if H", CSI,
      "g's error power averaged over all users instead of per user"),
    # ---- system --------------------------------------------------------------------------------------------
    m("sinr-interference-axis", SYS, "interference = gains.sum(-1) - signal", "interference = gains.sum(-2) - signal",
      SYSTEM + SOLVERS, "interference summed over receivers, not streams"),
    m("cascade-conj", SYS, "x = (x * theta_i.unsqueeze(-2)) @ H_i", "x = (x * theta_i.conj().unsqueeze(-2)) @ H_i",
      SYSTEM + SOLVERS, "Phi = diag(conj theta) on the user-side product"),
    m("normalize-power-sqrt", SYS, "return F * torch.sqrt(per_sample(power, norm_sq, 2) / norm_sq.clamp_min(eps))",
      "return F * (per_sample(power, norm_sq, 2) / norm_sq.clamp_min(eps))", SYSTEM + SOLVERS,
      "power normalisation without the sqrt"),
    m("hop-factors-index", SYS, "R = H[i] @ (phases[i - 1].unsqueeze(-1) * R)", "R = H[i] @ (phases[i].unsqueeze(-1) * R)",
      SYSTEM + SOLVERS, "hop factor R_i with the wrong hop's phases"),
    m("practical-phase-sign", SYS, "return (1 - beta_min) * ((torch.sin(angle - phi) + 1) / 2)",
      "return (1 - beta_min) * ((torch.sin(angle + phi) + 1) / 2)", HARDWARE, "beta(psi + phi) for beta(psi - phi)"),
    m("practical-exponent-half", SYS, ".clamp_min(0) ** alpha + beta_min", ".clamp_min(0) ** (alpha / 2) + beta_min",
      HARDWARE, "practical amplitude exponent halved"),
    m("practical-bracket", SYS, "((torch.sin(angle - phi) + 1) / 2)", "((torch.sin(angle - phi) + 1))",
      HARDWARE, "bracket (sin + 1) / 2 -> (sin + 1)"),
    m("feasible-amplitude-swap", SYS, "realised = realised * practical_amplitude(torch.angle(realised).detach(), "
      "hardware.beta_min,\n                                                  hardware.phi_rad, hardware.alpha)",
      "realised = realised * practical_amplitude(torch.angle(realised).detach(), hardware.beta_min,\n"
      "                                                  hardware.alpha, hardware.phi_rad)", HARDWARE,
      "phi and alpha swapped in the realised coefficient"),
    m("quantise-floor", SYS, "index = torch.round(torch.angle(theta)", "index = torch.floor(torch.angle(theta)",
      HARDWARE, "quantiser rounds down (off by half a level)"),
    m("ttd-ratio", SYS, "scaled = angle.unsqueeze(1) * frequency_ratio.to(angle).view(1, -1, 1)",
      "scaled = angle.unsqueeze(1) / frequency_ratio.to(angle).view(1, -1, 1)", WIDEBAND,
      "true-time-delay phase scaled f_c / f_s"),
    m("subcarrier-mean-sum", SYS, "return values if S == 1 else values.reshape(-1, S, *values.shape[1:]).mean(1)",
      "return values if S == 1 else values.reshape(-1, S, *values.shape[1:]).sum(1)", WIDEBAND,
      "band rate = sum over subcarriers, not the mean"),
    # ---- beamforming: closed forms ---------------------------------------------------------------------------
    m("water-filling-equal", BF + "linear.py", "powers_sorted = (level - inv_sorted).clamp_min(0.0)",
      "powers_sorted = (level > inv_sorted) * (P.unsqueeze(-1) / n_active.unsqueeze(-1))", SOLVERS,
      "water-filling -> equal power over the active users"),
    m("zf-wf-gain-sqrt", BF + "linear.py", "gains = 1.0 / (noise * col_norm_sq)",
      "gains = 1.0 / (noise * col_norm_sq.sqrt())", SOLVERS, "ZF stream gains 1 / ||pinv_k|| instead of its square"),
    m("rzf-regulariser", BF + "linear.py", "alpha = (K * noise / P).reshape(-1, 1, 1) if (P.ndim or noise.ndim) else K * noise / P",
      "alpha = (noise / P).reshape(-1, 1, 1) if (P.ndim or noise.ndim) else noise / P", SOLVERS,
      "RZF regulariser K sigma^2 / P -> sigma^2 / P"),
    m("mrt-conj", BF + "linear.py", "return normalize_power(h_eff.mH, power)", "return normalize_power(h_eff.mT, power)",
      SOLVERS, "MRT without the conjugate"),
    m("wmmse-receiver-conj", BF + "wmmse.py", "u = signal_amp / total.to(T_mat.dtype)",
      "u = signal_amp.conj() / total.to(T_mat.dtype)", SOLVERS + WIDEBAND, "MMSE receiver conjugated"),
    m("wmmse-regulariser-axis", BF + "wmmse.py",
      "reg = per_sample(noise_power, c) / per_sample(power, c) * c.sum(-1, keepdim=True)",
      "reg = per_sample(noise_power, c) / per_sample(power, c) * c.mean(-1, keepdim=True)", SOLVERS,
      "WMMSE regulariser sum_l c_l -> mean"),
    m("maxmin-renormalise", BF + "maxmin.py", "q_new = q_new * (P / q_new.sum(-1, keepdim=True)",
      "q_new = q_new * (P / q_new.sum(-2, keepdim=True)", SOLVERS, "uplink powers renormalised over the wrong axis"),
    m("nullspace-conj", BF + "nullspace.py", "target = h_eff.conj()  # [B, K, M]", "target = h_eff  # [B, K, M]",
      SOLVERS, "null-space projection of h_k instead of conj(h_k)"),
    # ---- beamforming: phase blocks and solvers ---------------------------------------------------------------
    m("element-step-sign", BF + "phases.py", "theta[:, n] = project_unit_modulus(b[:, n] - s)",
      "theta[:, n] = project_unit_modulus(b[:, n] + s)", SOLVERS + WIDEBAND, "element step b_n + sum A theta"),
    m("factored-step-sign", BF + "phases.py", "new = torch.sgn(fixed[n] - grad)", "new = torch.sgn(fixed[n] + grad)",
      SOLVERS + HARDWARE, "factored element step sign"),
    m("mm-step-sign", BF + "phases.py", "theta = feasible_phases(lam * theta - (A @ theta.unsqueeze(-1)).squeeze(-1) + b",
      "theta = feasible_phases(lam * theta + (A @ theta.unsqueeze(-1)).squeeze(-1) + b", SOLVERS,
      "MM step (lambda I + A) theta"),
    m("quadratic-b-sign", BF + "phases.py", "b = b - (ck.to(C.dtype).view(B, K, 1, 1) * d.unsqueeze(-1) * C.conj())",
      "b = b + (ck.to(C.dtype).view(B, K, 1, 1) * d.unsqueeze(-1) * C.conj())", SOLVERS + WIDEBAND,
      "direct-link term of b with the wrong sign"),
    m("alignment-conj", BF + "alignment.py", "theta[i] = feasible_phases((l * y).conj(), hardware)",
      "theta[i] = feasible_phases((l * y), hardware)", SOLVERS + HARDWARE,
      "alignment without the conjugate"),
    m("rate-direction-interference-sign", BF + "alignment.py",
      "c = a * (1.0 / total.unsqueeze(-1) - off / interference.unsqueeze(-1)).to(a.dtype)",
      "c = a * (1.0 / total.unsqueeze(-1) + off / interference.unsqueeze(-1)).to(a.dtype)", LEARNER,
      "sum-rate direction adds the interference term instead of subtracting it"),
    m("rate-direction-noise", BF + "alignment.py", "total = p.sum(-1) + 1.0", "total = p.sum(-1)", LEARNER,
      "sum-rate direction without the unit noise in T_k"),
    m("theta-one-floor-inverted", BF + "ao.py", "better = ref > rate", "better = ref < rate", SOLVERS,
      "the theta = 1 floor replaces the better result"),
    m("ao-prune-keeps-worst", BF + "ao.py", "ranks = live.view(restarts, B).argsort(0, descending=True)",
      "ranks = live.view(restarts, B).argsort(0)", SOLVERS, "AO's pruning keeps the worst restarts"),
    m("rcg-ascent-sign", BF + "rcg.py", "(-rate.sum()).backward()", "(rate.sum()).backward()", SOLVERS,
      "RCG descends the sum rate"),
    m("rcg-practical-swap", BF + "rcg.py", "practical_amplitude(a, hw.beta_min, hw.phi_rad, hw.alpha)",
      "practical_amplitude(a, hw.beta_min, hw.alpha, hw.phi_rad)", HARDWARE, "phi and alpha swapped in rcg's objective"),
    m("wideband-summed-quadratic", BF + "wideband.py", "A, b = A.view(B, S, N, N).sum(1), b.view(B, S, N).sum(1)",
      "A, b = A.view(B, S, N, N).sum(1), b.view(B, S, N)[:, 0]", WIDEBAND,
      "wideband phase block: b of the first subcarrier only"),
    m("shared-precoder-regulariser", BF + "wideband.py", "reg = c.sum(-1).view(-1, S).sum(1)",
      "reg = c.sum(-1).view(-1, S).mean(1)", WIDEBAND, "shared WMMSE regulariser averaged over subcarriers"),
    m("ttd-unwrap-sign", BF + "wideband.py", "c0 = torch.angle((theta.to(torch.complex128) * torch.exp(-1j * ref))",
      "c0 = torch.angle((theta.to(torch.complex128) * torch.exp(1j * ref))", WIDEBAND,
      "TTD unwrapping's common phase with the wrong sign"),
]

# Mutations that change no observable number (documented, not counted as survivors).
EQUIVALENT: dict[str, str] = {}


def copy_tree(dest: Path) -> None:
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", ".pytest_cache")
    for name in COPY:
        shutil.copytree(ROOT / name, dest / name, ignore=ignore)
    shutil.copy2(ROOT / "pyproject.toml", dest / "pyproject.toml")


def env_for(dest: Path) -> dict:
    env = dict(os.environ)
    env.update(OMP_NUM_THREADS=env.get("OMP_NUM_THREADS", "1"), WANDB_MODE="disabled", PYTHONDONTWRITEBYTECODE="1",
               PYTHONPATH=str(dest), MPLCONFIGDIR=str(dest / ".mpl"), WANDB_DIR=str(dest / ".wandb"))
    return env


EXCLUDE: list[str] = []  # --exclude: more test-name substrings to deselect (e.g. tests broken by unrelated work)


def run_tests(dest: Path, tests, timeout: float, first_failure: bool = True) -> tuple[str, str, float]:
    """('pass' | 'fail' | 'timeout', the first failing test or '', seconds)."""
    kexpr = " and ".join([DESELECT] + [f"not {name}" for name in EXCLUDE])
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-W", "ignore", "-k", kexpr,
           *(["-x"] if first_failure else []), *tests]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=dest, env=env_for(dest), capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return "timeout", "", time.perf_counter() - t0
    dt = time.perf_counter() - t0
    if proc.returncode == 0:
        return "pass", "", dt
    out = proc.stdout + proc.stderr
    hit = re.search(r"^(?:FAILED|ERROR) (\S+)", out, re.M)
    return "fail", hit.group(1) if hit else out.strip().splitlines()[-1][:120] if out.strip() else "", dt


def _terminate(signum, frame):  # SIGTERM: unwind (restores nothing in the checkout; removes the temporary copy)
    raise KeyboardInterrupt


def main(argv=None) -> int:
    signal.signal(signal.SIGTERM, _terminate)
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--only", nargs="*", help="mutation ids to run (default: all)")
    ap.add_argument("--list", action="store_true", help="list the mutations and exit")
    ap.add_argument("--no-baseline", action="store_true", help="skip the unmutated run")
    ap.add_argument("--timeout", type=float, default=600.0, help="seconds per pytest run (a timeout is caught)")
    ap.add_argument("--exclude", nargs="*", default=[], help="test-name substrings to deselect as well")
    args = ap.parse_args(argv)
    EXCLUDE[:] = args.exclude
    muts = [x for x in MUTATIONS if not args.only or x.id in args.only]
    if args.only and len(muts) != len(set(args.only)):
        ap.error(f"unknown ids: {sorted(set(args.only) - {x.id for x in MUTATIONS})}")
    if args.list:
        for x in muts:
            print(f"{x.id:30s} {x.path:38s} {x.what}")
        return 0
    sources = {}
    for x in muts:  # every mutation must still match its line: a stale table would silently "survive"
        text = sources.setdefault(x.path, (ROOT / x.path).read_text())
        count = text.count(x.old)
        if count != 1:
            raise SystemExit(f"mutation {x.id}: {x.old!r} occurs {count} times in {x.path} (expected once)")
    with tempfile.TemporaryDirectory(prefix="ris_thz_mutate_") as tmp:
        dest = Path(tmp)
        copy_tree(dest)
        probe = subprocess.run([sys.executable, "-c", "import ris_thz; print(ris_thz.__file__)"], cwd=dest,
                               env=env_for(dest), capture_output=True, text=True)
        if not probe.stdout.strip().startswith(str(dest)):
            raise SystemExit(f"the copy is not what imports: ris_thz from {probe.stdout.strip() or probe.stderr}")
        if not args.no_baseline:
            files = sorted({t for x in muts for t in x.tests})
            status, first, dt = run_tests(dest, files, args.timeout * 3, first_failure=False)
            print(f"baseline (unmutated copy, {len(files)} test files): {status} in {dt:.0f} s {first}", flush=True)
            if status != "pass":
                print("the unmutated tests fail: no mutation score")
                return 2
        caught, survived = [], []
        for i, x in enumerate(muts, 1):
            target = dest / x.path
            original = sources[x.path]
            target.write_text(original.replace(x.old, x.new))
            try:
                status, first, dt = run_tests(dest, x.tests, args.timeout)
            finally:
                target.write_text(original)
            ok = status != "pass"
            (caught if ok else survived).append(x)
            label = "caught  " if ok else ("equiv.  " if x.id in EQUIVALENT else "SURVIVED")
            by = f"by {first}" if status == "fail" else ("(timeout)" if status == "timeout" else "")
            print(f"[{i:2d}/{len(muts)}] {label} {x.id:30s} {dt:5.0f} s  {x.what}  {by}", flush=True)
    real = [x for x in survived if x.id not in EQUIVALENT]
    total = len(muts) - (len(survived) - len(real))
    print(f"\nmutation score: {len(caught)}/{total} caught ({100.0 * len(caught) / max(total, 1):.1f} %)"
          + (f", {len(survived) - len(real)} documented equivalent" if len(survived) > len(real) else ""))
    for x in survived:
        note = EQUIVALENT.get(x.id)
        print(f"  survived: {x.id} ({x.path}): {x.what}" + (f" -- equivalent: {note}" if note else ""))
    return 0 if not real else 1


if __name__ == "__main__":
    sys.exit(main())
