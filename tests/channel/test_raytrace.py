"""scenario=raytraced (Sionna RT): a free-space trace reproduces the project's own LoS channel for every hop,
reciprocity, the solvers on traced channels, the cache; config errors and a missing ray tracer as one line.

The tests that trace skip when the ``raytrace`` extra (sionna-rt) is absent, so ``make test`` never needs it;
``make test-raytrace`` runs this file alone."""

from __future__ import annotations

import dataclasses
import math
import sys

import pytest
import torch

from ris_thz.channel import make_generator, sample_channels, validate_scenario
from ris_thz.channel.config import ScenarioConfig
from ris_thz.channel.io import ChannelSetConfig
from ris_thz.channel.raytrace import RaytraceConfig
from ris_thz.channel.raytrace.trace import configure_llvm, nearest_range_frequency
from ris_thz.channel.sources import raytrace_path, trace_key

GAIN_TOL_DB, PHASE_TOL_RAD = 0.5, 0.1  # the free-space agreement the traced channels must reach


@pytest.fixture(scope="module")
def rt():
    configure_llvm()
    return pytest.importorskip("sionna.rt", reason="the raytrace extra (sionna-rt) is not installed")


def _cfg(tmp_path, **raytrace) -> ScenarioConfig:
    rtc = RaytraceConfig(**{"scene": "free_space", "drops": 3, "max_depth": 0, "samples_per_src": 1000, **raytrace})
    return ScenarioConfig(kind="raytraced", num_hops=2, users=2, antennas=4, ris_elements=16, distance_m=6.0,
                          path=str(tmp_path / "trace.npz"), raytrace=rtc)


def _twin(cfg: ScenarioConfig) -> ScenarioConfig:
    """The project's own LoS model of the same layout: geometric, pure LoS, isotropic elements, same users."""
    return dataclasses.replace(cfg, kind="geometric", path=None, raytrace=RaytraceConfig(), channel_set=ChannelSetConfig(),
                               rician_k_h=math.inf,
                               rician_k_g=math.inf, rician_k_w=math.inf)


def _agreement(traced: torch.Tensor, model: torch.Tensor) -> tuple[float, float]:
    """(max |gain difference| dB, max |phase difference| rad) over every element pair."""
    traced, model = traced.to(torch.complex128), model.to(torch.complex128)
    gain = (20 * (traced.abs() / model.abs()).log10()).abs().max()
    phase = torch.angle(traced * model.conj()).abs().max()
    return float(gain), float(phase)


@pytest.mark.parametrize("element_model", ["isotropic", "aperture"])
def test_free_space_trace_is_the_projects_los_channel(rt, tmp_path, element_model):
    """aperture: every traced path weighted by sqrt(G_t G_r), G = 4 pi A cos theta / lambda^2 at the path's own
    departure / arrival angle, is the project's aperture LoS channel (17 dBi per RIS side at broadside)."""
    cfg = dataclasses.replace(_cfg(tmp_path), element_model=element_model)
    cfg.channel_set.heldout_fraction = 1.0
    traced = sample_channels(cfg, 3, split="heldout")
    # the same drops: pure LoS draws nothing before the users, so the twin's generator gives the same positions
    model = sample_channels(_twin(cfg), 3, generator=make_generator(cfg.raytrace.drop_seed))
    report = {}
    for name, a, b in [*((f"H_{i + 1}", traced.H[i], model.H[i]) for i in range(2)), ("g", traced.g, model.g),
                       ("w", traced.w, model.w)]:
        report[name] = _agreement(a, b)
    print(f"free-space agreement, {element_model} (max dB, max rad):", report)
    for name, (gain_db, phase_rad) in report.items():
        assert gain_db < GAIN_TOL_DB and phase_rad < PHASE_TOL_RAD, (name, gain_db, phase_rad)


def test_trace_is_reciprocal(rt, tmp_path):
    """Every path traced A -> B is traced B -> A with the same delay and the same coefficient (interactions and
    patterns are reciprocal); the summed channel agrees as far as Sionna's float32 path lengths allow."""
    from ris_thz.channel.raytrace.trace import load_scene, trace_link, traced_paths

    cfg = _cfg(tmp_path, scene="simple_street_canyon", max_depth=3, samples_per_src=100000)
    scene, _ = load_scene(rt, cfg)
    a = torch.tensor([[0.0, 0.0, 1.5], [12.0, -2.0, 2.0]], dtype=torch.float64).numpy()
    b = torch.tensor([[20.0, -6.0, 1.5], [-20.0, 3.0, 1.5], [20.0, 0.0, 1.5]], dtype=torch.float64).numpy()
    fa, ftau, fvalid = traced_paths(rt, scene, a, b, cfg)  # [3, 2, P]
    ba, btau, bvalid = traced_paths(rt, scene, b, a, cfg)  # [2, 3, P']
    multipath, worst = 0, (0.0, 0.0)
    for r in range(3):
        for t in range(2):
            f_order = torch.argsort(ftau[r, t].masked_fill(~fvalid[r, t], float("inf")))[: int(fvalid[r, t].sum())]
            b_order = torch.argsort(btau[t, r].masked_fill(~bvalid[t, r], float("inf")))[: int(bvalid[t, r].sum())]
            assert len(f_order) == len(b_order) >= 1
            multipath += len(f_order) > 2
            assert torch.allclose(ftau[r, t, f_order], btau[t, r, b_order], rtol=0, atol=1e-12)  # < 0.3 mm / c
            gain_db, phase_rad = _agreement(fa[r, t, f_order], ba[t, r, b_order])
            worst = (max(worst[0], gain_db), max(worst[1], phase_rad))
    print("reciprocity per path (max dB, max rad):", worst)
    assert worst[0] < 0.01 and worst[1] < 1e-3, worst  # float32 Fresnel / angle arithmetic: ~1e-3 dB
    assert multipath >= 3  # wall reflections were traced, not only the LoS and the ground
    forward, _ = trace_link(rt, scene, a, b, cfg, 0.0)
    backward, _ = trace_link(rt, scene, b, a, cfg, 0.0)
    gain_db, phase_rad = _agreement(forward, backward.T)
    print("reciprocity of the summed channel (max dB, max rad):", (gain_db, phase_rad))
    assert gain_db < 0.1 and phase_rad < 0.02, (gain_db, phase_rad)


def test_solvers_run_unchanged_on_traced_channels(rt, tmp_path):
    from ris_thz.evaluation import run_schemes

    cfg = _cfg(tmp_path)
    cfg.channel_set.heldout_fraction = 1.0
    channels = sample_channels(cfg, 3, split="heldout")
    rows = run_schemes(channels, ["zf_no_ris", "zf_wf", "align", "ao"], power=cfg.tx_power_w, bandwidth_hz=12e9)
    rate = {s: torch.tensor([r["sum_rate"] for r in rows if r["scheme"] == s]) for s in ("zf_wf", "align", "ao")}
    assert all(bool(torch.isfinite(v).all()) for v in rate.values())
    assert bool((rate["ao"] >= rate["zf_wf"] - 1e-6).all())  # optimised phases never lose to theta = 1


def test_a_trace_is_cached_and_keyed_by_config(rt, tmp_path, monkeypatch):
    import ris_thz.channel.raytrace.trace as trace

    cfg = _cfg(tmp_path)
    first = sample_channels(cfg, 2, generator=make_generator(0))
    assert raytrace_path(cfg).is_file()

    def no_second_trace(*args, **kwargs):
        raise AssertionError("traced twice")

    monkeypatch.setattr(trace, "trace_scenario", no_second_trace)
    again = sample_channels(cfg, 2, generator=make_generator(0))
    assert torch.equal(first.g, again.g)
    other = dataclasses.replace(cfg, distance_m=7.0)
    assert trace_key(other) != trace_key(cfg)
    with pytest.raises(ValueError, match=r"^path: .* holds the trace of another configuration"):
        sample_channels(other, 2, generator=make_generator(0))


# ---- without the ray tracer --------------------------------------------------------------------------------
def test_explicit_ris_centres_replace_the_placement_and_face_the_users(tmp_path):
    from ris_thz.channel.geometry import scenario_layout
    from ris_thz.channel.raytrace.trace import device_positions

    base = _cfg(tmp_path)
    layout = scenario_layout(dataclasses.replace(base, kind="geometric", path=None))
    same = dataclasses.replace(base, raytrace=dataclasses.replace(base.raytrace,
                                                                  ris_centres_m=layout.ris_centres.tolist()))
    a, b = device_positions(base), device_positions(same)
    assert all(torch.equal(a[k], b[k]) for k in a)  # the placement's own centres: the same devices
    users = [[10.0, 8.0, 0.0], [12.0, 8.0, 0.0]]
    moved = dataclasses.replace(base, raytrace=dataclasses.replace(
        base.raytrace, ris_centres_m=[[3.0, 4.0, 0.0], [10.0, -1.0, 0.0]], user_positions_m=users))
    pos = device_positions(moved)
    centre = pos["ris_positions_m_2"].mean(0)
    assert torch.allclose(centre, torch.tensor([10.0, -1.0, 0.0], dtype=torch.float64), atol=1e-12)
    # RIS 2 faces by the bisector of RIS 1 and the users' mean position [11, 8, 0] (ris_facing=bisector)
    to_prev = torch.tensor([-7.0, 5.0, 0.0], dtype=torch.float64)
    to_next = torch.tensor([1.0, 9.0, 0.0], dtype=torch.float64)
    bisector = to_prev / to_prev.norm() + to_next / to_next.norm()
    assert torch.allclose(pos["ris_normals"][1], bisector / bisector.norm(), atol=1e-12)
    with pytest.raises(ValueError, match=r"^raytrace.ris_centres_m: must be num_hops = 2 "):
        validate_scenario(dataclasses.replace(base, raytrace=dataclasses.replace(base.raytrace,
                                                                                 ris_centres_m=[[1.0, 0.0, 0.0]])))


def test_raytrace_config_errors_name_the_key(tmp_path):
    ok = _cfg(tmp_path)
    validate_scenario(ok)
    cases = [(dict(drops=0), r"^raytrace.drops: "), (dict(materials="thz"), r"^raytrace.materials: "),
             (dict(user_positions_m=[[1.0, 0.0, 0.0]] * 3), r"^raytrace.user_positions_m: .*multiple of users = 2"),
             (dict(origin_m=[0.0, 0.0]), r"^raytrace.origin_m: ")]
    for change, message in cases:
        with pytest.raises(ValueError, match=message):
            validate_scenario(dataclasses.replace(ok, raytrace=dataclasses.replace(ok.raytrace, **change)))
    with pytest.raises(ValueError, match=r"^direct_blockage_db: has no effect for kind=raytraced"):
        validate_scenario(dataclasses.replace(ok, direct_blockage_db=10.0))
    validate_scenario(dataclasses.replace(ok, element_model="aperture"))  # applied to every traced path
    with pytest.raises(ValueError, match=r"^element_model: "):
        validate_scenario(dataclasses.replace(ok, element_model="dish"))
    with pytest.raises(ValueError, match=r"^raytrace: has no effect for kind=geometric"):
        validate_scenario(dataclasses.replace(ok, kind="geometric", path=None))


def test_missing_ray_tracer_is_one_line_naming_kind(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "sionna", None)  # import sionna.rt -> ImportError
    monkeypatch.setitem(sys.modules, "sionna.rt", None)
    with pytest.raises(ValueError, match=r"^kind: raytraced needs sionna-rt .* make install-raytrace") as err:
        sample_channels(_cfg(tmp_path / "none"), 2, generator=make_generator(0))
    assert "\n" not in str(err.value)


def test_itu_ranges_clamp_to_the_nearest_edge():
    ranges = [(0.1, 100.0), (220.0, 450.0)]  # glass
    assert nearest_range_frequency(ranges, 60e9) == 60e9
    assert nearest_range_frequency(ranges, 120e9) == pytest.approx(100e9, rel=1e-5)
    assert nearest_range_frequency(ranges, 200e9) == pytest.approx(220e9, rel=1e-5)
    assert nearest_range_frequency(ranges, 300e9) == 300e9
    assert nearest_range_frequency([(1.0, 100.0)], 120e9) < 100e9  # inside Sionna's open interval
