"""The wall-time estimate (``python -m ris_thz.figures estimate=true|counts``): its work counts are what the runner
does, a unit cost is measured on the real setting, bad values are refused in one line."""

import json

import pytest
import torch

import ris_thz.training.policy as training_policy
from ris_thz.config import effective_config
from ris_thz.experiments import estimate as E
from ris_thz.experiments import runner


def _by_kind(parts, kind):
    return [w for p in parts for w in p.work if w.kind == kind]


def test_steps_figure_counts_equal_the_runs_the_runner_starts(tmp_path, monkeypatch):
    runs = []

    def fake_run_drl(cfg, out_dir, *, distance, seed, num_channels):
        tc = effective_config(runner.train_config(cfg, {"seed": seed, "budget.eval_channels": num_channels}))
        runs.append((int(tc.budget.episodes) * int(tc.budget.episode_steps), int(tc.num_envs)))
        return {"best_sum_rate": torch.zeros(num_channels), "metrics": []}

    monkeypatch.setattr(runner, "run_drl", fake_run_drl)
    common = ["scenario_plots=false", "figure.part=1"]
    runner.run_figure("fig_power", "smoke", tmp_path, common, progress=False)
    parts = E.figure_parts("fig_power", "smoke", common)
    train = _by_kind(parts, "online_train")
    assert sum(w.calls for w in train) == len(runs) == runner.count_units(
        runner.compose_figure("fig_power", "smoke", common).figure)
    assert sum(w.units for w in train) == sum(steps for steps, _ in runs)
    assert {w.batch for w in train} == {b for _, b in runs}
    # random search: as many tries as env steps, on every channel of the run
    rs = _by_kind(parts, "random_search")
    assert sum(w.units for w in rs) == sum(steps * b for steps, b in runs)


def test_distance_figure_counts_equal_the_solver_and_training_calls(tmp_path, monkeypatch):
    solved, trained, evaluated = [], [], []

    def fake_run_schemes(channels, schemes, **kw):
        solved.append(channels.batch_size)
        return [{"sum_rate": 1.0, "throughput_gbps": 1.0}] * channels.batch_size

    def fake_train_policy(cfg, out_dir, *, distance, seed, num_channels, distance_range=None):
        tc = effective_config(runner.train_config(cfg, {"mode": "heldout"}))
        trained.append((int(tc.budget.episodes) * int(tc.budget.episode_steps), int(tc.num_envs)))
        return {}

    def fake_policy_rows(run_dir, channels, **kw):
        evaluated.append(channels.batch_size)
        return []

    monkeypatch.setattr(runner, "run_schemes", fake_run_schemes)
    monkeypatch.setattr(runner, "train_policy", fake_train_policy)
    monkeypatch.setattr(training_policy, "policy_rows", fake_policy_rows)  # what the runner calls
    monkeypatch.setattr(runner, "figure_meta", lambda *a, **k: {})
    common = ["scenario_plots=false", "figure.distances=[2,20]"]
    for part in (2, 3):  # AO single hop, the single-hop held-out policy
        runner.run_figure("fig_comparison", "smoke", tmp_path, common + [f"figure.part={part}"], progress=False)
    parts = [p for part in (2, 3) for p in E.figure_parts("fig_comparison", "smoke", common + [f"figure.part={part}"])
             if p.part >= 0]  # part -1: the figure's own composition
    solve = _by_kind(parts, "solve")
    assert [p.method for p in parts] == ["ao", "policy"]
    assert sum(w.calls for w in solve) == len(solved) and sum(w.units for w in solve) == sum(solved)
    (train,) = _by_kind(parts, "policy_train")
    assert [(train.units, train.batch)] == trained
    (ev,) = _by_kind(parts, "policy_eval")
    assert ev.calls == 1 + len(evaluated) and ev.units == ev.batch * (1 + len(evaluated))  # + its own summary


def test_counts_mode_writes_csv_and_json_without_measuring(tmp_path):
    result = E.estimate_figures(["fig_power"], "smoke", ["figure.part=0"], mode="counts")
    assert result["total_hours"] is None and all(r["seconds"] is None for r in result["rows"])
    csv_path, json_path = E.write_estimate(result, tmp_path)
    assert csv_path.read_text().startswith(",".join(E.ROW_FIELDS))
    assert json.loads(json_path.read_text())["figures"]["fig_power"]["parts"] == 1
    assert "## fig_power: 1 parts" in E.format_table(result)


def test_a_unit_cost_is_measured_on_the_real_setting_and_cached():
    est = E.Estimator(measure=True, cap_s=0.5, log=lambda m: None)
    parts = E.figure_parts("fig_comparison", "smoke", ["figure.part=0"], est)  # RZF without RIS
    (w,) = _by_kind(parts, "solve")
    cost = est.cost(w)
    assert cost.per_call >= 0 and cost.per_unit >= 0 and cost.per_call + cost.per_unit * w.batch > 0
    assert est.cost(w) is cost  # cached by setting
    seconds = w.calls * cost.per_call + w.units * cost.per_unit
    assert 0 < seconds < 60


def test_fit_sizes_recovers_a_linear_cost_and_stops_at_the_real_size():
    calls = []

    def run(b):
        calls.append(b)
        return 0.01 + 0.001 * b

    c = E.fit_sizes(run, 1000, cap_s=1.0)
    assert c.per_call == pytest.approx(0.01, rel=1e-6) and c.per_unit == pytest.approx(0.001, rel=1e-6)
    assert max(calls) < 1000
    calls.clear()
    c = E.fit_sizes(run, 8, cap_s=10.0)
    assert max(calls) == 8 and c.per_unit == 0 and c.per_call == pytest.approx(0.018)


@pytest.mark.parametrize("value", ["maybe", 3, "counts!"])
def test_bad_estimate_values_are_one_line_errors(value):
    with pytest.raises(ValueError, match=r"^estimate: expected true, false or counts, got") as err:
        E.parse_mode(value)
    assert "\n" not in str(err.value)


def test_estimate_modes():
    assert E.parse_mode(False) is None and E.parse_mode(None) is None and E.parse_mode("false") is None
    assert E.parse_mode(True) == "measure" and E.parse_mode("true") == "measure"
    assert E.parse_mode("counts") == "counts"


def test_wideband_policies_count_no_polish_as_their_runs_do_none():
    """A wideband run's summary scores band rates beside the wideband schemes and polishes nothing (training.run),
    so fig_wideband counts no polish rows; a narrowband distance figure does (its summary's AO polish)."""
    def kinds(name):
        result = E.estimate_figures([name], "quick", mode="counts")
        return {r["kind"] for r in result["rows"]}

    assert "policy_eval" in kinds("fig_wideband") and "polish" not in kinds("fig_wideband")
    assert "polish" in kinds("fig_power")
