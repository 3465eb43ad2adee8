"""fig_raytraced (kind raytraced): the user line, the RIS-gain summary and its claims, the plot from the CSVs, the
figure kept out of the default set and refused in one line without the ray tracer; with the raytrace extra one
part of the figure end to end, its LoS flags checked against the scene's building footprints.

The end-to-end test skips without sionna-rt (``make test-raytrace`` runs this file with it)."""

from __future__ import annotations

import importlib.util
import math

import pytest

from ris_thz.experiments import raytraced
from ris_thz.experiments.raytraced import (CSV_FIELDS, DEVICE_FIELDS, PATH_FIELDS, SCENE_FIELDS, line_positions,
                                           options, ris_gains)
from ris_thz.experiments.runner import compose_figure, load_figure, write_csv
from ris_thz.experiments.suite import EXTRA_FIGURES, known_figures, select


def test_line_positions_are_evenly_spaced_and_include_both_ends():
    pts = line_positions({"start_m": [22.0, 0.0, 0.0], "stop_m": [22.0, 38.0, 1.0], "positions": 5})
    assert pts[0] == [22.0, 0.0, 0.0] and pts[-1] == [22.0, 38.0, 1.0]
    steps = [math.dist(a, b) for a, b in zip(pts, pts[1:])]
    assert all(math.isclose(s, math.hypot(38.0, 1.0) / 4, rel_tol=1e-12) for s in steps)


@pytest.mark.parametrize("spec, match", [({"positions": 1}, r"^figure.raytraced.positions: "),
                                         ({"start_m": [0.0, 1.0]}, r"^figure.raytraced.start_m: "),
                                         ({"stop": [0.0, 1.0, 2.0]}, r"^figure.raytraced: unknown key")])
def test_bad_line_options_name_the_key(spec, match):
    with pytest.raises(ValueError, match=match):
        options({"raytraced": spec})


def test_the_figure_is_outside_the_default_set_and_refused_without_the_extra(monkeypatch):
    assert "fig_raytraced" in known_figures() and EXTRA_FIGURES == {"fig_raytraced": "raytrace"}
    assert "fig_raytraced" not in select([])  # make figures: never needs the ray tracer
    cfg = compose_figure("fig_raytraced", "quick")  # composes without the extra
    assert cfg.figure.kind == "raytraced" and cfg.scenario.kind == "raytraced" and cfg.users == 1
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name.startswith("sionna") else real(name, *a))
    with pytest.raises(ValueError, match=r"^only: fig_raytraced needs the raytrace extra .*make install-raytrace$"):
        select(["fig_raytraced"])


def _rows():
    """Two curves on four positions (two in LoS, two blocked), gains chosen by hand."""
    base = [10.0, 8.0, 2.0, 1.0]
    ris = [10.1, 8.1, 3.0, 2.0]  # +0.1 in LoS, +1.0 blocked
    rows = []
    for curve, method, values in (("no RIS", "zf_no_ris", base), ("AO, one RIS hop", "ao", ris)):
        for b, v in enumerate(values):
            rows.append({"panel": "p", "curve": curve, "method": method, "position": b, "x_m": 22.0, "y_m": 10.0 * b,
                         "z_m": 1.5, "los": int(b < 2), "sum_rate": v / 12.0, "throughput_gbps": v,
                         "solve_time_ms": 1.0})
    return rows


def test_ris_gains_and_claims_average_the_gain_in_and_out_of_los():
    [gain] = ris_gains(_rows())
    assert gain["curve"] == "AO, one RIS hop"
    assert math.isclose(gain["los"][0], 0.1, abs_tol=1e-12) and gain["los"][1] == 2
    assert math.isclose(gain["blocked"][0], 1.0, abs_tol=1e-12) and gain["blocked"][1] == 2
    assert math.isclose(gain["base_blocked"], 1.5) and math.isclose(gain["max"], 1.0)
    [claim] = raytraced.assess_raytraced({}, _rows())
    assert claim["verdict"] == "holds" and "+1.000 Gbps on average over 2 blocked" in claim["ours"]
    flat = [dict(r, throughput_gbps=r["throughput_gbps"] if r["method"] == "zf_no_ris" else
                 [10.0, 8.0, 2.0, 1.0][r["position"]]) for r in _rows()]
    assert raytraced.assess_raytraced({}, flat)[0]["verdict"] == "does not hold"  # no gain anywhere


def test_plot_and_report_section_come_from_the_csvs(tmp_path):
    from ris_thz.experiments.plotting import plot_figure
    from ris_thz.experiments.report import figure_section
    from ris_thz.rundir import write_json_atomic

    fig_dir = tmp_path / "fig_raytraced"
    fig_dir.mkdir()
    write_csv(fig_dir / "raytraced.csv", CSV_FIELDS, _rows())
    write_csv(fig_dir / "scene.csv", SCENE_FIELDS, [{"object": "b", "material": "brick", "x_min": 30.0, "x_max": 40.0,
                                                     "y_min": 10.0, "y_max": 30.0, "height_m": 20.0}])
    write_csv(fig_dir / "devices.csv", DEVICE_FIELDS,
              [{"panel": "p", "curve": "AO, one RIS hop", "device": d, "index": j, "x_m": x, "y_m": y, "z_m": 1.5}
               for d, j, x, y in [("bs", 0, 0.0, 0.0), ("ris_1", 0, 29.0, 12.0)] + [("user", b, 22.0, 10.0 * b)
                                                                                   for b in range(4)]])
    write_csv(fig_dir / "paths.csv", PATH_FIELDS,
              [{"panel": "p", "curve": "AO, one RIS hop", "link": "bs-ris_1", "rx": 0, "path": 0, "los": 1,
                "gain_db": -100.0, "vertex": j, "x_m": x, "y_m": y, "z_m": 1.5} for j, (x, y) in enumerate([(0, 0), (29, 12)])])
    spec = compose_figure("fig_raytraced", "smoke").figure
    from omegaconf import OmegaConf

    write_json_atomic(fig_dir / "figure.json", {
        "figure": OmegaConf.to_container(spec, resolve=True), "panels": [], "scale": "smoke", "wall_s": 1.0,
        "csv": "raytraced.csv", "budget": {"episodes": 1, "episode_steps": 1, "init_random_frames": 1},
        "knobs": {"hop": 1, "users": 1, "antennas": 8, "ris_elements": 64, "tx_power_w": 10.0, "rician_k": 1.0,
                  "lr": 1e-3, "seed": 0},
        "network": {"actor_hidden": [8], "critic_hidden": [8]}, "env": {"action_mode": "phases", "init": "x"},
        "agent": {"name": "ddpg", "gamma": 0.99}, "mode": "online", "policy": None})
    png = plot_figure(fig_dir)
    assert png.is_file() and png.stat().st_size > 10_000
    text, claims = figure_section(fig_dir)
    assert "**What is traced and what is modelled.**" in text
    assert "| p | AO, one RIS hop | 9.100 | 2.500 | 2 / 2 |" in text  # mean Gbps in LoS / blocked
    assert [c["verdict"] for c in claims] == ["holds"]


def _blocked(a, b, boxes) -> bool:
    """Whether the segment a -> b (top view) crosses any footprint box (sampled every 1 cm)."""
    n = int(math.dist(a, b) / 0.01) + 1
    for k in range(n + 1):
        x, y = a[0] + (b[0] - a[0]) * k / n, a[1] + (b[1] - a[1]) * k / n
        if any(x0 < x < x1 and y0 < y < y1 for x0, x1, y0, y1 in boxes):
            return True
    return False


def test_one_part_end_to_end_los_flags_match_the_buildings(tmp_path, monkeypatch):
    from ris_thz.channel.raytrace.trace import configure_llvm

    configure_llvm()
    pytest.importorskip("sionna.rt", reason="the raytrace extra (sionna-rt) is not installed")
    from ris_thz.experiments.runner import run_figure

    monkeypatch.chdir(tmp_path)  # the trace cache (runs/.cache/raytrace) in tmp_path
    fig_dir = run_figure("fig_raytraced", "smoke", tmp_path / "out", [
        "figure.part=1", "figure.raytraced.positions=5", "ris_elements=16", "antennas=4"], progress=False)
    meta, rows = load_figure(fig_dir)
    assert [int(r["position"]) for r in rows] == list(range(5)) and {r["method"] for r in rows} == {"ao"}
    boxes = [(float(b["x_min"]), float(b["x_max"]), float(b["y_min"]), float(b["y_max"]))
             for b in load_csv(fig_dir / "scene.csv")]
    assert len(boxes) == 6  # the street canyon's six buildings (the floor is not drawn)
    devices = load_csv(fig_dir / "devices.csv")
    bs = [d for d in devices if d["device"] == "bs"]
    bs_xy = (sum(float(d["x_m"]) for d in bs) / len(bs), sum(float(d["y_m"]) for d in bs) / len(bs))
    flags = [bool(r["los"]) for r in rows]
    expected = [not _blocked(bs_xy, (r["x_m"], r["y_m"]), boxes) for r in rows]
    assert flags == expected and True in flags and False in flags  # the line turns the corner
    assert all(r["throughput_gbps"] > 0 for r in rows)
    # a second run reads the cached trace and top view: no tracer call at all
    import ris_thz.channel.raytrace.trace as trace

    monkeypatch.setattr(trace, "trace_scenario", lambda *a, **k: pytest.fail("traced twice"))
    monkeypatch.setattr(trace, "path_polylines", lambda *a, **k: pytest.fail("paths traced twice"))
    again = run_figure("fig_raytraced", "smoke", tmp_path / "again", [
        "figure.part=1", "figure.raytraced.positions=5", "ris_elements=16", "antennas=4"], progress=False)
    assert [r["sum_rate"] for r in load_figure(again)[1]] == [r["sum_rate"] for r in rows]


def load_csv(path):
    import csv

    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_the_runner_writes_the_modules_csv_fields():
    from ris_thz.experiments.runner import CSV_FIELDS as RUNNER_FIELDS, CSV_NAMES

    assert RUNNER_FIELDS["raytraced"] == CSV_FIELDS and CSV_NAMES["raytraced"] == "raytraced.csv"


def test_learned_curve_is_skipped_without_a_checkpoint_and_is_the_policys_action_with_one(tmp_path, monkeypatch):
    from ris_thz.channel.raytrace.trace import configure_llvm

    configure_llvm()
    pytest.importorskip("sionna.rt", reason="the raytrace extra (sionna-rt) is not installed")
    from hydra_cache import tiny_train_cfg

    from ris_thz.channel.config import as_scenario_config
    from ris_thz.evaluation import heldout_channels
    from ris_thz.experiments.runner import compose, figure_plan, run_figure
    from ris_thz.training import evaluate_policy
    from ris_thz.training import run as train_run

    monkeypatch.chdir(tmp_path)
    sizes = ["ris_elements=16", "antennas=4"]
    policy_part = ["figure.part=6", "figure.raytraced.positions=3", *sizes]
    with pytest.raises(ValueError, match=r"^figure.raytraced.checkpoint: 'nope' does not exist"):
        options({"raytraced": {"checkpoint": "nope"}})
    skipped = run_figure("fig_raytraced", "smoke", tmp_path / "none", policy_part, progress=False)
    assert load_figure(skipped)[1] == []  # no checkpoint: the learned curve has no rows
    run_dir = tmp_path / "policy"
    train_run(tiny_train_cfg("hop=2", "users=1", *sizes), run_dir, progress=False)  # the curve's sizes
    fig_dir = run_figure("fig_raytraced", "smoke", tmp_path / "out",
                         [*policy_part, f"figure.raytraced.checkpoint={run_dir}"], progress=False)
    rows = load_figure(fig_dir)[1]
    assert [r["method"] for r in rows] == ["policy"] * 3
    plan = figure_plan("fig_raytraced", "smoke", [*policy_part, f"figure.raytraced.checkpoint={run_dir}"])
    [task] = plan.tasks
    cfg = compose(list(task.overrides) + raytraced.position_overrides(plan.cfg.figure))
    assert cfg.scenario.element_model == "aperture" and cfg.hop == 2
    channels = heldout_channels(as_scenario_config(cfg.scenario), 3, 0, "cpu")  # the figure's cached trace
    rate = evaluate_policy(run_dir, channels, refine_steps=1, noise_sigma=0.0)[0]
    assert [r["sum_rate"] for r in rows] == rate.double().tolist()
