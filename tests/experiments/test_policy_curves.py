"""Distance figures' DRL curves as held-out policies (``method: policy``): ONE training run per (panel, curve) over
the figure's distance axis (``figure.policy.distance_range``, default [min, max] of ``figure.distances``; its own
summary at ``figure.policy.distance``), its single action evaluated on the classical curves' seeded channels at
EVERY distance.

One small figure run (module fixture) is shared: fig_rician at smoke scale with a two-panel grid given on the
command line (3 policy curves, 2 AO curves of the same settings), the trainer and both evaluators wrapped so that
the calls and the channels they received are recorded.
"""

import collections
import dataclasses
import json

import pytest
import torch
from omegaconf import OmegaConf

import ris_thz.training as training
import ris_thz.training.policy as training_policy
from ris_thz.channel.config import as_scenario_config
from ris_thz.evaluation import heldout_channels, heldout_seed
from ris_thz.experiments import runner
from ris_thz.experiments.plotting import plot_figure
from ris_thz.experiments.report import figure_section, policy_line
from ris_thz.experiments.runner import compose, compose_figure, load_figure, run_figure, tasks
from ris_thz.experiments.suite import known_figures
from ris_thz.training import evaluate_policy

DIST = [2.0, 10.0, 20.0]  # fig_rician's smoke grid: the policies train over [2, 20] m, their summary at 10 m
P1, P2 = "scenario=paper", "scenario=paper_aperture"
POL1, POL2 = "DRL, I=1, K_H=K_g=K_w=1", "DRL, I=2, K_H=K_g=K_w=1"
AO1 = "AO, I=1, K_H=K_g=K_w=1 (reference)"
# (panel, [(label, method, overrides)]): the policy curves of P2 share P1's labels on purpose (one run per
# (panel, curve), not per label)
GRID = [(P1, [(POL1, "policy", ["hop=1"]), (AO1, "ao", ["hop=1"])]),
        (P2, [(POL1, "policy", ["hop=1"]), (POL2, "policy", ["hop=2"]), (AO1, "ao", ["hop=1"])])]
NUM_POLICIES = 3


def _q(items):
    return "[" + ",".join(f"'{i}'" for i in items) + "]"


def panels_override(grid) -> str:
    """``figure.panels=[...]`` in Hydra's override grammar."""
    panels = []
    for label, curves in grid:
        cs = ",".join(f"{{label:'{c}',method:{m},overrides:{_q(o)}}}" for c, m, o in curves)
        panels.append(f"{{label:'{label}',overrides:{_q([label])},curves:[{cs}]}}")
    return "figure.panels=[" + ",".join(panels) + "]"


OVERRIDES = [panels_override(GRID), "scenario_plots=false", "budget.num_threads=1"]


@pytest.fixture(scope="module")
def figure_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("figs")
    calls, policy_seen, scheme_seen = [], [], []
    real_run, real_eval, real_schemes = training.run, training_policy.evaluate_policy, runner.run_schemes

    def counting_run(cfg, out_dir, **kw):
        calls.append((str(out_dir), float(cfg.distance), cfg.mode, OmegaConf.to_container(cfg)["distance_range"]))
        return real_run(cfg, out_dir, **kw)

    def recording_eval(run_dir, channels, **kw):
        policy_seen.append((str(run_dir), channels, kw))
        return real_eval(run_dir, channels, **kw)

    def recording_schemes(channels, schemes, **kw):
        scheme_seen.append((kw["distance_m"], channels))
        return real_schemes(channels, schemes, **kw)

    torch.set_num_threads(1)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(training, "run", counting_run)  # what runner.train_policy calls
        mp.setattr(training_policy, "evaluate_policy", recording_eval)  # what policy_rows calls
        mp.setattr(runner, "run_schemes", recording_schemes)
        fig_dir = run_figure("fig_rician", "smoke", out, OVERRIDES, progress=False)
    # (the training runs evaluate the learner they hold, without evaluate_policy: only the figure's calls are here)
    assert all(s[2].get("refine_steps") == 1 and s[2].get("noise_sigma") == 0.0 for s in policy_seen)
    return {"dir": fig_dir, "calls": calls, "policy_seen": policy_seen, "scheme_seen": scheme_seen,
            "cfg": compose_figure("fig_rician", "smoke", OVERRIDES)}


def curve_config(cfg, panel_label, curve_label):
    """The resolved (panel, curve) config, composed independently of the runner's loop."""
    for _, panel, curve in tasks(cfg.figure):
        if panel.label == panel_label and curve.label == curve_label:
            base = ["+experiment=fig_rician", "scale=smoke"] + runner.scale_overrides(cfg, "smoke", OVERRIDES)
            return compose(base + OVERRIDES + list(panel.overrides) + list(curve.overrides))
    raise KeyError((panel_label, curve_label))


def test_policy_trained_exactly_once_per_panel_and_curve_in_heldout_mode_over_the_figure_distances(figure_run):
    calls = figure_run["calls"]
    fig_dir = figure_run["dir"]
    expected = {str(fig_dir / "policy" / runner.slug(p) / runner.slug(c))
                for p, curves in GRID for c, m, _ in curves if m == "policy"}
    assert len(calls) == NUM_POLICIES and {c[0] for c in calls} == expected  # once each, none twice
    assert all(d == 10.0 and mode == "heldout" and d_range == [2.0, 20.0] for _, d, mode, d_range in calls)
    checkpoints = sorted((fig_dir / "policy").rglob("checkpoint.pt"))
    assert len(checkpoints) == NUM_POLICIES
    # the learner and budget are figure.policy's (not the app's DDPG scale_overrides: no MLP widths on a GNN)
    run_cfg = OmegaConf.load(checkpoints[0].parent / "config.yaml")
    assert run_cfg.agent.algorithm == "sumrate" and run_cfg.network.kind == "gnn"
    assert run_cfg.budget.episode_steps == 2 and run_cfg.num_envs == 4 and run_cfg.scenario.distance_m == 10.0
    assert list(run_cfg.distance_range) == [2.0, 20.0]  # the run itself trained over the axis


def test_policy_distance_range_defaults_to_the_axis_and_a_point_range_trains_at_one_distance():
    fig = compose_figure("fig_rician", "smoke", []).figure
    assert runner.policy_distance_range(fig) == [min(fig.distances), max(fig.distances)]
    fig.policy.distance_range = [5.0, 12.0]
    assert runner.policy_distance_range(fig) == [5.0, 12.0]
    fig.policy.distance_range = [10.0, 10.0]  # the former single-distance policy
    assert runner.policy_distance_range(fig) is None
    # a one-distance figure (fig_hardware's sweeps) trains at that distance
    hw = compose_figure("fig_hardware", "smoke", []).figure
    assert len(set(hw.distances)) == 1 and runner.policy_distance_range(hw) is None


def test_policy_curve_has_a_value_at_every_distance_of_the_panel(figure_run):
    meta, rows = load_figure(figure_run["dir"])
    n = meta["figure"]["num_channels"]
    cells = collections.Counter((r["panel"], r["curve"], r["distance_m"]) for r in rows if r["method"] == "policy")
    want = {(p, c, d) for p, curves in GRID for c, m, _ in curves if m == "policy" for d in DIST}
    assert set(cells) == want and set(cells.values()) == {n}
    assert all(r["throughput_gbps"] > 0 and r["sum_rate"] > 0 for r in rows)
    # the policy sees the AO curve's channels (same setting, same seed) at every distance; run_schemes was called
    # in task order: P1's AO curve (3 distances), then P2's
    assert len(figure_run["policy_seen"]) == NUM_POLICIES * len(DIST)
    for i, panel in enumerate((P1, P2)):
        run_dir = str(figure_run["dir"] / "policy" / runner.slug(panel) / runner.slug(POL1))
        got = [s[1] for s in figure_run["policy_seen"] if s[0] == run_dir]
        ref = figure_run["scheme_seen"][i * len(DIST):(i + 1) * len(DIST)]
        assert len(got) == len(DIST) and [d for d, _ in ref] == DIST
        for g, (_, r) in zip(got, ref):
            assert torch.equal(g.w, r.w) and torch.equal(g.g, r.g)
            assert all(torch.equal(a, b) for a, b in zip(g.H, r.H))
        assert not torch.equal(got[0].w, got[-1].w)  # and the distance does change them (path loss)


def test_policy_values_at_the_training_distance_equal_evaluate_policy_on_those_channels(figure_run):
    cfg = figure_run["cfg"]
    _, rows = load_figure(figure_run["dir"])
    for panel, curve in [(P1, POL1), (P2, POL2)]:
        pcfg = curve_config(cfg, panel, curve)
        sc = dataclasses.replace(as_scenario_config(pcfg.scenario), distance_m=10.0)
        channels = heldout_channels(sc, cfg.figure.num_channels, heldout_seed(pcfg), torch.device("cpu"))
        run_dir = figure_run["dir"] / "policy" / runner.slug(panel) / runner.slug(curve)
        want = evaluate_policy(run_dir, channels, refine_steps=1, noise_sigma=0.0)[0]
        got = sorted(((int(r["channel"]), r["sum_rate"]) for r in rows
                      if r["panel"] == panel and r["curve"] == curve and r["distance_m"] == 10.0))
        assert [c for c, _ in got] == list(range(cfg.figure.num_channels))
        torch.testing.assert_close(torch.tensor([v for _, v in got], dtype=torch.float64), want.double(),
                                   rtol=1e-12, atol=0.0)
        # the training run's own held-out set is the same channels: its single-action mean is the curve's at 10 m
        summary = json.loads((run_dir / "summary.json").read_text())
        assert summary["policy_single_action"]["mean_sum_rate"] == pytest.approx(float(want.double().mean()),
                                                                                 rel=1e-9)


def test_report_and_plot_state_the_training_range_and_what_is_out_of_distribution(figure_run):
    fig_dir = figure_run["dir"]
    meta, _ = load_figure(fig_dir)
    assert meta["policy"]["distance_m"] == 10.0 and meta["policy"]["in_grid"]
    assert meta["policy"]["distance_range_m"] == [2.0, 20.0]
    assert meta["policy"]["agent"] == "sumrate" and meta["policy"]["network"]["kind"] == "gnn"
    text, claims = figure_section(fig_dir)
    assert "**over d in [2, 20] m**" in text and "out of distribution for the policy" not in text
    assert "DDPG `agent=" not in text  # no online DDPG curve in this figure
    assert any("held-out policy, 2 updates x 4 ch over 2-20 m" in c["verdict"] for c in claims)
    assert plot_figure(fig_dir).stat().st_size > 10_000
    # the same report for a single-distance policy (figure.policy.distance_range=[10,10]) names the others
    point = json.loads(json.dumps(meta))
    point["policy"]["distance_range_m"] = None
    line = policy_line(point)
    assert "**at d = 10 m only**" in line and "**At d = 2, 20 m the channels are out of distribution" in line


def test_distance_figures_use_policy_curves_trained_inside_their_grid_at_every_scale():
    distance_figs = [n for n in known_figures()
                     if OmegaConf.load(f"conf/experiment/{n}.yaml").figure.get("kind") == "distance"]
    assert sorted(distance_figs) == ["fig_comparison", "fig_hardware", "fig_rician", "fig_settings"]
    # (every scale of each: test_figures_configs.test_experiment_composes_at_every_scale, one compose per scale)
    for name in distance_figs:
        # the former per-distance online DDPG runs stay one override away
        old = compose_figure(name, "quick", ["figure.drl_method=drl"]).figure
        assert all(c.method == "drl" for p in old.panels for c in p.curves if c.label.startswith("DRL"))


def test_drl_method_must_be_policy_or_drl(tmp_path):
    with pytest.raises(ValueError, match="figure.drl_method: expected 'policy' or 'drl'"):
        run_figure("fig_rician", "smoke", tmp_path, ["figure.drl_method=ao", "figure.part=0"], progress=False)


def test_online_drl_curve_still_runs_at_drl_distances_only(tmp_path):
    """``figure.drl_method=drl``: the former form, one online run per drl distance (here one)."""
    over = ["figure.drl_method=drl", "figure.drl_distances=[10]", "figure.part=0", "scenario_plots=false",
            "budget.num_threads=1"]
    fig_dir = run_figure("fig_rician", "smoke", tmp_path, over, progress=False)
    _, rows = load_figure(fig_dir)
    assert {r["method"] for r in rows} == {"drl"} and {r["distance_m"] for r in rows} == {10.0}
    assert (fig_dir / "drl").is_dir() and not (fig_dir / "policy").exists()
