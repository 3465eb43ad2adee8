"""Per-element ray-traced channels of the multi-hop RIS system with Sionna RT (extra ``ris_thz[raytrace]``).

Sionna RT has no RIS object; for the channel an RIS is a planar array of N_i point elements, so each hop is
traced between point antennas (isotropic, vertically polarised, one per BS antenna, RIS element and user):
BS -> RIS 1 (the elements as receivers), RIS i -> RIS i+1, RIS I -> users (elements as transmitters) and the
direct BS -> users link. The traced entry of element pair (r, t) is

    h_rt = sum_p a_p sqrt(G_t(cos theta_t,p) G_r(cos theta_r,p)) e^{-j 2 pi d_p / lambda} e^{-kappa d_p / 2},
    d_p = c tau_p

with Sionna's path coefficients a_p (free-space spreading lambda / (4 pi d), the interactions' Fresnel
coefficients, the antenna patterns; no carrier phase) and delays tau_p; the carrier phase is
:func:`ris_thz.channel.carrier_phase` of the unfolded length (eq. modelthz1) and the molecular absorption
:func:`ris_thz.channel.absorption_loss` of it (eq. modelthz3: Sionna models no atmosphere). The cascade of
``system.cascaded_channel`` then makes the RIS path. Elements are points: the RIS panels are not scene
objects (they neither block nor scatter). G_t, G_r are the RIS element gains of ``scenario.element_model``
(:func:`ris_thz.channel.element_gain`, 1 at a BS antenna or a user) at the cosine between the element normal and
the path's own direction of departure / arrival: ``isotropic`` (the default, the paper's per-hop Friis) is 1;
``aperture`` is the physical-aperture element G = 4 pi A cos theta / lambda^2, A = (s lambda)^2 (17.0 dBi at
broadside for s = 2 lambda; 0 behind the panel), applied path by path as the project's own model applies it to
its LoS ray (:func:`ris_thz.channel.fading.link_amplitude`), so a free-space trace reproduces
``sample_channels`` with the same element model.

Materials at THz: Sionna RT 2.2 evaluates the ITU-R P.2040-4 fits, whose frequency ranges reach into the THz
band for concrete, brick, wood, marble, plasterboard, plywood (110-330 GHz), glass, ceiling board, floorboard
(to 400-450 GHz), but end at 100 GHz for metal and 10 GHz for the ground types. ``raytrace.materials=itu`` uses
them as Sionna evaluates them (Sionna refuses a frequency outside a material's ranges: metal at 120 GHz);
``itu_clamped`` evaluates such a material at the nearest edge of its ranges (metal at 120 GHz: its 100 GHz
values), an extrapolation. The file's provenance lists, for every material, the permittivity and conductivity
it was traced with, the frequency they were evaluated at and whether that is inside the material's ranges.
"""

from __future__ import annotations

import dataclasses
import glob
import os
import re
import time
from pathlib import Path

import numpy as np
import torch

from ..config import ScenarioConfig
from ..constants import SPEED_OF_LIGHT
from ..container import Channels
from ..fading import carrier_phase
from ..geometry import Layout, draw_user_positions, scenario_layout
from ..geometry import _facing as ris_facing_normals
from ..io import save_channel_set
from ..pathloss import absorption_loss, element_gain
from ..random import make_generator
from ..scenario import absorption_coefficient, scenario_noise_power_w

MIN_LLVM = 16  # Dr.Jit's LLVM backend fails on LLVM 14 / 15 ("Cannot select: fmaximum")
INSTALL_HINT = "make install-raytrace (pip install 'ris_thz[raytrace]' and apt-get install libllvm19)"


def llvm_candidates() -> list[tuple[int, str]]:
    """(major version, path) of the libLLVM shared libraries of the system, newest first."""
    found = {}
    for pattern in ("/usr/lib/*/libLLVM.so.*", "/usr/lib/*/libLLVM-*.so*", "/usr/lib/llvm-*/lib/libLLVM*.so*",
                    "/usr/lib64/libLLVM*.so*", "/usr/local/lib/libLLVM*.so*"):
        for path in glob.glob(pattern):
            match = re.search(r"libLLVM[.-]?(?:so\.)?(\d+)", os.path.basename(path)) or \
                re.search(r"llvm-(\d+)", path)
            if match:
                found.setdefault(path, int(match.group(1)))
    return sorted(((v, p) for p, v in found.items()), reverse=True)


def configure_llvm() -> str | None:
    """Set ``DRJIT_LIBLLVM_PATH`` to the newest system libLLVM >= :data:`MIN_LLVM` unless it is set already
    (before Dr.Jit is imported); returns the path used (None: none found, Dr.Jit's own search then runs)."""
    if os.environ.get("DRJIT_LIBLLVM_PATH"):
        return os.environ["DRJIT_LIBLLVM_PATH"]
    for version, path in llvm_candidates():
        if version >= MIN_LLVM:
            os.environ["DRJIT_LIBLLVM_PATH"] = path
            return path
    return None


def import_sionna_rt():
    """``sionna.rt`` with Dr.Jit pointed at a usable LLVM; a one-line ValueError naming ``kind`` without it."""
    llvm = configure_llvm()
    try:
        import sionna.rt as rt
    except ImportError as err:
        raise ValueError(f"kind: raytraced needs sionna-rt ({err}); install it with {INSTALL_HINT}") from None
    except Exception as err:  # noqa: BLE001  (Dr.Jit without a usable LLVM raises at import)
        raise ValueError(f"kind: raytraced: sionna-rt does not start ({type(err).__name__}: {err}); LLVM used: "
                         f"{llvm or 'none found'} (needs LLVM >= {MIN_LLVM}: {INSTALL_HINT})") from None
    return rt


def nearest_range_frequency(ranges, frequency_hz: float) -> float:
    """``frequency_hz`` if it lies inside one of ``ranges`` ((lo, hi) in GHz), else the nearest range edge (Hz),
    moved 1 ppm inside the range (Sionna's ranges are open intervals)."""
    f = frequency_hz / 1e9
    if any(lo < f < hi for lo, hi in ranges):
        return frequency_hz
    edges = [(abs(f - hi), hi * (1 - 1e-6)) for lo, hi in ranges] + [(abs(f - lo), lo * (1 + 1e-6)) for lo, hi in ranges]
    return min(edges)[1] * 1e9


def load_scene(rt, cfg: ScenarioConfig):
    """The Sionna scene of ``cfg.raytrace.scene`` at ``cfg.frequency_hz`` with its materials set by
    ``raytrace.materials``; returns (scene, {material: (eps_r, sigma S/m, frequency used Hz)})."""
    name = cfg.raytrace.scene
    if name == "free_space":
        scene = rt.load_scene()
    else:
        file = getattr(rt.scene, name, None) if not name.endswith(".xml") else name
        if not isinstance(file, str) or not Path(file).is_file():
            builtin = sorted(n for n in dir(rt.scene) if str(getattr(rt.scene, n)).endswith(".xml"))
            raise ValueError(f"raytrace.scene: {name!r} is neither a built-in Sionna scene ({', '.join(builtin)}), "
                             "free_space nor an existing .xml scene file")
        scene = rt.load_scene(file, merge_shapes=True)
    if cfg.raytrace.materials == "itu_clamped":
        from sionna.rt.radio_materials.itu import ITU_MATERIALS_PROPERTIES, itu_material

        for mat in scene.radio_materials.values():
            itu_type = getattr(mat, "itu_type", None)
            if itu_type in ITU_MATERIALS_PROPERTIES:
                f_eval = nearest_range_frequency(list(ITU_MATERIALS_PROPERTIES[itu_type]), float(cfg.frequency_hz))
                mat.frequency_update_callback = (lambda f, t=itu_type, fe=f_eval: itu_material(t, fe))
    try:
        scene.frequency = float(cfg.frequency_hz)
    except ValueError as err:
        raise ValueError(f"raytrace.materials: {err} ({cfg.frequency_hz:g} Hz); raytrace.materials=itu_clamped "
                         "evaluates each ITU material at the edge of its range") from None
    from sionna.rt.radio_materials.itu import ITU_MATERIALS_PROPERTIES

    used = {}
    for key, mat in scene.radio_materials.items():
        itu_type = getattr(mat, "itu_type", None)
        ranges = list(ITU_MATERIALS_PROPERTIES.get(itu_type, {}))
        f_used = nearest_range_frequency(ranges, float(cfg.frequency_hz)) if ranges else float(cfg.frequency_hz)
        used[key] = {"itu_type": itu_type, "relative_permittivity": _scalar(mat.relative_permittivity),
                     "conductivity_s_per_m": _scalar(mat.conductivity), "evaluated_at_hz": f_used,
                     "specified_ranges_ghz": ranges, "in_range": f_used == float(cfg.frequency_hz)}
    return scene, used


def _scalar(value) -> float:
    return float(np.asarray(value).reshape(-1)[0])


def traced_paths(rt, scene, tx_points: np.ndarray, rx_points: np.ndarray, cfg: ScenarioConfig, *,
                 directions: bool = False):
    """Sionna's paths from every point of ``tx_points`` [T, 3] to every point of ``rx_points`` [R, 3] (scene
    coordinates, m): (a [R, T, P] complex128 path coefficients without the carrier phase, tau [R, T, P] delays
    in s, valid [R, T, P] bool); with ``directions`` also (k_t, k_r) [R, T, P, 3] float64 unit vectors: the
    direction of departure at the transmitter and the direction of arrival at the receiver (pointing from the
    receiver back along the arriving ray), u(theta, phi) = (sin theta cos phi, sin theta sin phi, cos theta) of
    Sionna's zenith / azimuth angles."""
    paths = solve_paths(rt, scene, tx_points, rx_points, cfg)
    shape = (len(rx_points), len(tx_points), -1)
    a_re, a_im = (np.asarray(part, dtype=np.float64) for part in paths.a)  # [R, 1, T, 1, P]
    a = torch.from_numpy(a_re + 1j * a_im).reshape(shape)
    tau = torch.from_numpy(np.asarray(paths.tau, dtype=np.float64)).reshape(a.shape)  # [R, T, P]
    valid = torch.from_numpy(np.asarray(paths.valid).astype(bool)).reshape(a.shape)
    if not directions:
        return a, tau, valid
    k_t, k_r = (unit_direction(np.asarray(theta, dtype=np.float64), np.asarray(phi, dtype=np.float64)).reshape(
        *a.shape, 3) for theta, phi in ((paths.theta_t, paths.phi_t), (paths.theta_r, paths.phi_r)))
    return a, tau, valid, k_t, k_r


def solve_paths(rt, scene, tx_points: np.ndarray, rx_points: np.ndarray, cfg: ScenarioConfig):
    """Sionna's ``Paths`` between single isotropic V-polarised antennas at ``tx_points`` [T, 3] and
    ``rx_points`` [R, 3] (scene coordinates, m), with the tracer options of ``cfg.raytrace``."""
    import mitsuba as mi

    rtc = cfg.raytrace
    for name in list(scene.transmitters) + list(scene.receivers):
        scene.remove(name)
    scene.tx_array = rt.PlanarArray(num_rows=1, num_cols=1, pattern="iso", polarization="V")
    scene.rx_array = rt.PlanarArray(num_rows=1, num_cols=1, pattern="iso", polarization="V")
    # zero-padded names: the devices come out in the points' order whether the tracer keeps insertion or name order
    for j, p in enumerate(tx_points):
        scene.add(rt.Transmitter(name=f"tx{j:06d}", position=mi.Point3f(*map(float, p))))
    for r, p in enumerate(rx_points):
        scene.add(rt.Receiver(name=f"rx{r:06d}", position=mi.Point3f(*map(float, p))))
    return rt.PathSolver()(scene=scene, max_depth=int(rtc.max_depth), samples_per_src=int(rtc.samples_per_src),
                           max_num_paths_per_src=max(1000, int(rtc.samples_per_src)), synthetic_array=True,
                           los=bool(rtc.los), specular_reflection=bool(rtc.specular_reflection),
                           diffuse_reflection=bool(rtc.diffuse_reflection), refraction=bool(rtc.refraction),
                           seed=int(rtc.seed))


def unit_direction(theta: np.ndarray, phi: np.ndarray) -> torch.Tensor:
    """Unit vectors [..., 3] (float64) of zenith angles ``theta`` and azimuths ``phi`` (rad)."""
    theta, phi = torch.from_numpy(theta), torch.from_numpy(phi)
    return torch.stack([theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()], dim=-1)


def path_element_gain(cfg: ScenarioConfig, k_t: torch.Tensor, k_r: torch.Tensor, tx_normal: torch.Tensor | None,
                      rx_normal: torch.Tensor | None) -> torch.Tensor:
    r"""Amplitude weight :math:`\sqrt{G_{tx}(\cos\theta_t) G_{rx}(\cos\theta_r)}` [R, T, P] of every traced
    path: the RIS element gains of :func:`ris_thz.channel.element_gain` (``scenario.element_model``; e.g.
    ``aperture``: :math:`G = 4 \pi A \cos\theta / \lambda^2`, :math:`A = (s \lambda)^2`, 0 behind the panel)
    at the cosine between the element normal and the path's direction of departure (``k_t``) / arrival (``k_r``,
    towards where the ray comes from), as :func:`ris_thz.channel.fading.link_amplitude` weights the LoS ray of
    the project's own model; 1 at an end without a normal (a BS antenna, a user)."""
    gain = torch.ones(k_t.shape[:-1], dtype=torch.float64)
    for k, normal, side in ((k_t, tx_normal, "tx"), (k_r, rx_normal, "rx")):
        if normal is not None:
            cos = (k * normal.to(torch.float64)).sum(-1)
            gain = gain * element_gain(cfg.element_model, cos, side=side, spacing_wl=float(cfg.element_spacing_wl),
                                       cos_q_exponent=float(cfg.cos_q_exponent))
    return gain.sqrt()


def trace_link(rt, scene, tx_points: np.ndarray, rx_points: np.ndarray, cfg: ScenarioConfig, kappa_per_m: float,
               tx_normal: torch.Tensor | None = None, rx_normal: torch.Tensor | None = None
               ) -> tuple[torch.Tensor, dict]:
    """The traced channel [R, T] (complex128) from every point of ``tx_points`` [T, 3] to every point of
    ``rx_points`` [R, 3] (scene coordinates, m): h_rt = sum_p a_p sqrt(G_tx G_rx) e^{-j 2 pi d_p / lambda}
    e^{-kappa d_p / 2} (module docstring; the element gains of :func:`path_element_gain` when the ends are RIS
    elements with these normals and ``element_model`` is not isotropic), and path statistics."""
    weighted = cfg.element_model != "isotropic" and (tx_normal is not None or rx_normal is not None)
    traced = traced_paths(rt, scene, tx_points, rx_points, cfg, directions=weighted)
    a, tau, valid = traced[:3]
    length = (tau * SPEED_OF_LIGHT).clamp_min(0.0)
    wavelength = SPEED_OF_LIGHT / float(cfg.frequency_hz)
    per_path = a * carrier_phase(length, wavelength, torch.complex128) * absorption_loss(kappa_per_m, length)
    if weighted:
        per_path = per_path * path_element_gain(cfg, traced[3], traced[4], tx_normal, rx_normal)
    h = torch.where(valid, per_path, torch.zeros((), dtype=per_path.dtype)).sum(-1)
    counts = valid.sum(-1)
    stats = {"paths_max": int(counts.max()), "paths_mean": float(counts.double().mean()),
             "pairs_without_path": int((counts == 0).sum())}
    return h, stats


def placed_layout(cfg: ScenarioConfig, layout: Layout) -> Layout:
    """``layout`` with the RIS centres of ``raytrace.ris_centres_m`` (layout coordinates, m) when given, each
    facing by ``scenario.ris_facing`` along the chain BS -> RIS 1 -> ... -> RIS I -> the users' mean position
    (``raytrace.user_positions_m``; else the layout's user centre)."""
    rtc = cfg.raytrace
    if rtc.ris_centres_m is None:
        return layout
    centres = torch.tensor(rtc.ris_centres_m, dtype=torch.float64).reshape(-1, 3)
    target = layout.user_centre if rtc.user_positions_m is None else torch.tensor(
        rtc.user_positions_m, dtype=torch.float64).reshape(-1, 3).mean(0)
    normals = ris_facing_normals(centres, layout.bs_position, target, cfg.ris_facing)
    return dataclasses.replace(layout, ris_centres=centres, ris_normals=normals)


def device_positions(cfg: ScenarioConfig) -> dict[str, torch.Tensor]:
    """Layout coordinates (m, float64) of the BS antennas [M, 3], each RIS's elements [N_i, 3], the RIS normals
    [I, 3] and the users [B, K, 3] (``raytrace.user_positions_m`` in rows of K, else ``drops`` drops of the
    scenario's user layout from ``drop_seed``)."""
    geometric = dataclasses.replace(cfg, kind="geometric", path=None)
    layout = placed_layout(cfg, scenario_layout(geometric))
    out = {"bs_positions_m": layout.bs_elements(int(cfg.antennas)), "ris_normals": layout.ris_normals}
    for i in range(int(cfg.num_hops)):
        out[f"ris_positions_m_{i + 1}"] = layout.ris_elements(i)
    rt = cfg.raytrace
    K = int(cfg.users)
    if rt.user_positions_m is not None:
        out["user_positions_m"] = torch.tensor(rt.user_positions_m, dtype=torch.float64).reshape(-1, K, 3)
    else:
        drop = dataclasses.replace(geometric, user_positions="per_sample")
        out["user_positions_m"] = draw_user_positions(drop, layout, int(rt.drops), make_generator(int(rt.drop_seed)))
    return out


def trace_scenario(cfg: ScenarioConfig, path: str | Path, key: str) -> Path:
    """Trace ``cfg`` (kind raytraced) and write its channel set to ``path`` (provenance: the key, the scene, the
    materials used, the tool versions, the trace time)."""
    rt = import_sionna_rt()
    import drjit
    import mitsuba

    start = time.perf_counter()
    geometric = dataclasses.replace(cfg, kind="geometric", path=None)
    kappa = absorption_coefficient(geometric)
    positions = device_positions(cfg)
    origin = torch.tensor(cfg.raytrace.origin_m, dtype=torch.float64)
    users = positions["user_positions_m"]
    B, K, M, I = users.shape[0], users.shape[1], int(cfg.antennas), int(cfg.num_hops)
    scene, materials = load_scene(rt, cfg)
    chain = [positions["bs_positions_m"]] + [positions[f"ris_positions_m_{i + 1}"] for i in range(I)]

    def scene_points(x: torch.Tensor) -> np.ndarray:
        return (x.reshape(-1, 3) + origin).numpy()

    normals = [None] + list(positions["ris_normals"])  # node i of the chain (the BS has none)
    stats = {}
    H = []
    for i in range(I):
        h, stats[f"H_{i + 1}"] = trace_link(rt, scene, scene_points(chain[i]), scene_points(chain[i + 1]), cfg, kappa,
                                            normals[i], normals[i + 1])
        H.append(h[None])
    g = None
    if I:
        h, stats["g"] = trace_link(rt, scene, scene_points(chain[-1]), scene_points(users), cfg, kappa, normals[-1])
        g = h.reshape(B, K, -1)
    h, stats["w"] = trace_link(rt, scene, scene_points(chain[0]), scene_points(users), cfg, kappa)
    w = h.reshape(B, K, M)
    seconds = time.perf_counter() - start
    dtype = getattr(torch, cfg.dtype)
    channels = Channels(H=[h_i.to(dtype).expand(B, -1, -1) for h_i in H], g=None if g is None else g.to(dtype),
                        w=w.to(dtype), noise_power=scenario_noise_power_w(geometric))
    provenance = {
        "source": "sionna-rt", "trace_key": key, "scenario": dataclasses.asdict(cfg),
        "scene": cfg.raytrace.scene, "origin_m": list(cfg.raytrace.origin_m),
        "materials_mode": cfg.raytrace.materials, "materials": materials,
        "material_note": "ITU-R P.2040-4 fits as Sionna RT evaluates them; in_range false: evaluated at the edge "
                         "of the material's specified ranges (itu_clamped), an extrapolation to this frequency",
        "elements": ("V-polarised point antennas; RIS elements weighted per path by element_model="
                     f"{cfg.element_model} at the path's departure / arrival angle (isotropic: 1); RIS panels are "
                     "not scene objects"),
        "absorption": {"kappa_per_m": kappa, "model": cfg.absorption.model,
                       "applied": "exp(-kappa d / 2) on every path's unfolded length"},
        "paths": stats, "trace_seconds": seconds,
        "versions": {"sionna_rt": getattr(rt, "__version__", "unknown"), "mitsuba": mitsuba.__version__,
                     "drjit": drjit.__version__, "mitsuba_variant": mitsuba.variant(),
                     "DRJIT_LIBLLVM_PATH": os.environ.get("DRJIT_LIBLLVM_PATH")},
    }
    scene_positions = {k: v + origin for k, v in positions.items() if k != "ris_normals"}
    scene_positions["ris_normals"] = positions["ris_normals"]
    save_channel_set(path, channels, carrier_hz=float(cfg.frequency_hz), bandwidth_hz=float(cfg.bandwidth_hz),
                     provenance=provenance, positions=scene_positions, shared_hops=True)
    return Path(path)


# ---- what a top view of a trace draws (fig_raytraced) ------------------------------------------------------
def scene_footprints(rt, cfg: ScenarioConfig) -> list[dict]:
    """Top-view footprint of every object of ``cfg.raytrace.scene`` that stands up (height > 0.1 m: buildings,
    not the floor): its name, material and the x / y bounds (m) and height of its mesh's vertices (a box's exact
    footprint; a bounding box for any other shape). The scene is loaded without merging its shapes (the traced
    scene merges the objects of one material, whose joint bounds would cover the streets between them)."""
    name = cfg.raytrace.scene
    if name == "free_space":
        return []
    scene = rt.load_scene(name if name.endswith(".xml") else getattr(rt.scene, name), merge_shapes=False)
    out = []
    for key, obj in sorted(scene.objects.items()):
        v = np.asarray(obj.mi_mesh.vertex_positions_buffer(), dtype=np.float64).reshape(-1, 3)
        lo, hi = v.min(0), v.max(0)
        if hi[2] - lo[2] > 0.1:
            out.append({"object": key, "material": getattr(obj.radio_material, "name", ""), "x_min": lo[0],
                        "x_max": hi[0], "y_min": lo[1], "y_max": hi[1], "height_m": hi[2] - lo[2]})
    return out


def path_polylines(rt, scene, tx_point: np.ndarray, rx_points: np.ndarray, cfg: ScenarioConfig) -> list[dict]:
    """The traced paths from one point ``tx_point`` [3] to every point of ``rx_points`` [R, 3] (scene
    coordinates, m) as polylines: per valid path ``{"rx": r, "path": p, "los": no interaction, "gain_db":
    20 log10 |a_p|, "vertices": [[x, y, z], ...] from the transmitter over every interaction to the receiver]``."""
    paths = solve_paths(rt, scene, np.asarray(tx_point, dtype=np.float64).reshape(1, 3), rx_points, cfg)
    R = len(rx_points)
    a_re, a_im = (np.asarray(part, dtype=np.float64).reshape(R, -1) for part in paths.a)
    valid = np.asarray(paths.valid).astype(bool).reshape(R, -1)
    depth = int(cfg.raytrace.max_depth)
    if depth:
        vertices = np.asarray(paths.vertices, dtype=np.float64).reshape(depth, R, -1, 3)
        kinds = np.asarray(paths.interactions).reshape(depth, R, -1)
    out = []
    for r in range(R):
        for p in np.flatnonzero(valid[r]):
            hops = [vertices[d, r, p].tolist() for d in range(depth) if kinds[d, r, p] != 0] if depth else []
            out.append({"rx": r, "path": int(p), "los": not hops,
                        "gain_db": float(10 * np.log10(a_re[r, p] ** 2 + a_im[r, p] ** 2 + 1e-300)),
                        "vertices": [list(map(float, tx_point))] + hops + [list(map(float, rx_points[r]))]})
    return out
