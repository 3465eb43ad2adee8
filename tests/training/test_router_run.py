"""The learned router through the apps: ``python -m ris_thz.train scenario=paper_network`` (tiny, seconds) writes a
run dir whose summary holds the held-out single action beside route / fixed_chain / wmmse_no_ris / random phases,
``python -m ris_thz.evaluate ... checkpoint=<run>`` scores it on the same channels, and the refusals."""

from __future__ import annotations

import csv
import json

import pytest

from cli import assert_one_line_error, cli_inprocess

SIZES = ["scenario=paper_network", "ris_elements=8", "antennas=4", "users=2", "scenario.network.num_ris=2"]
TINY = [*SIZES, "network=router", "budget=smoke", "budget.num_threads=1", "num_envs=2", "budget.episodes=1",
        "budget.episode_steps=3", "budget.eval_channels=3", "network.hidden=8", "network.layers=1",
        "network.ascent_steps=1", "network.precoder_steps=2", "network.eval_precoder_steps=3"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    run = tmp_path_factory.mktemp("router") / "run"
    code, err = cli_inprocess("ris_thz.train", *TINY, f"out_dir={run}",
                              hydra_dir=run.parent / "hydra")
    assert code == 0, err
    return run


def test_train_writes_the_run_dir_with_the_single_action_beside_the_baselines(trained):
    for name in ("metrics.csv", "summary.json", "checkpoint.pt", "config.yaml"):
        assert (trained / name).is_file(), name
    s = json.loads((trained / "summary.json").read_text())
    label = s["label"]
    assert label == "sumrate_heldout"
    assert set(s["schemes"]) == {"route", "fixed_chain", "wmmse_no_ris", "random_search_1", label}
    single = s["policy_single_action"]
    assert single["mean_sum_rate"] == pytest.approx(s["schemes"][label]["mean_sum_rate"])
    for name in ("route", "fixed_chain", "wmmse_no_ris"):
        assert single["ratio_to"][name] == pytest.approx(single["mean_sum_rate"] / s["schemes"][name]["mean_sum_rate"])
        assert single["ms_ratio_to"][name] > 0
    assert single["ms_per_channel"] > 0 and single["random_phases_mean_sum_rate"] > 0
    assert s["train"]["updates"] == 3
    rows = list(csv.DictReader((trained / "metrics.csv").open()))
    assert rows and int(rows[-1]["updates"]) == 3


def test_evaluate_scores_the_checkpoint_on_the_same_channels(trained, tmp_path):
    out = tmp_path / "eval"
    code, err = cli_inprocess("ris_thz.evaluate", *SIZES, f"checkpoint={trained}", "seed=10000", "num_channels=3",
                              "schemes=[wmmse_no_ris,policy]", f"out_dir={out}", hydra_dir=tmp_path / "hydra")
    assert code == 0, err
    rows = list(csv.DictReader((out / "results.csv").open()))
    policy = [float(r["sum_rate"]) for r in rows if r["scheme"] == "sumrate_heldout"]
    assert len(policy) == 3
    s = json.loads((trained / "summary.json").read_text())  # the run's held-out set: seed 0 + eval_seed_offset
    assert sum(policy) / 3 == pytest.approx(s["policy_single_action"]["mean_sum_rate"], rel=1e-5)
    no_ris = [float(r["sum_rate"]) for r in rows if r["scheme"] == "wmmse_no_ris"]
    assert sum(no_ris) / 3 == pytest.approx(s["schemes"]["wmmse_no_ris"]["mean_sum_rate"], rel=1e-6)


@pytest.mark.parametrize("overrides, key, fragment", [
    (["scenario=paper_network", "agent=ddpg"], "agent", "network=router"),
    (["network=router"], "network", "scenario.kind=network"),
    (["scenario=paper_network", "mode=online"], "mode", "heldout"),
    (["scenario=paper_network", "network=gnn"], "network", "network=router"),
    (["scenario=paper_network", "network.hidden=8"], "network", "network=router"),
])
def test_refusals_name_the_key(overrides, key, fragment, tmp_path):
    code, err = cli_inprocess("ris_thz.train", *overrides, "budget=smoke", f"out_dir={tmp_path / 'run'}",
                              hydra_dir=tmp_path / "hydra")
    assert_one_line_error(code, err, key, fragment)
    assert not (tmp_path / "run").exists()  # refused before anything is written
