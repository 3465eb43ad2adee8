import csv
import json
import math
import subprocess
import sys

import pytest
import torch
from hydra import compose, initialize_config_dir

from ris_thz.beamforming import solve
from ris_thz.config import CONF_DIR
from ris_thz.channel.config import as_scenario_config as scenario_from_cfg
from ris_thz.evaluate import evaluate
from ris_thz.evaluation import ci95, heldout_channels as held_out_channels, run_schemes, summarize


def compose_eval(overrides):
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        return compose("evaluate", overrides=overrides)


def test_evaluate_writes_rows_and_summary_for_each_distance(tmp_path):
    cfg = compose_eval(
        ["hop=1", "users=2", "ris_elements=16", "num_channels=6", "schemes=[zf_no_ris,zf_wf,method2]",
         "distances=[4.0,8.0]"]
    )
    result = evaluate(cfg, tmp_path)
    rows = list(csv.DictReader(open(tmp_path / "results.csv")))
    assert len(rows) == 2 * 3 * 6
    summary = json.loads((tmp_path / "summary.json").read_text())["summary"]
    assert {(s["distance_m"], s["scheme"]) for s in summary} == {
        (d, s) for d in (4.0, 8.0) for s in ("zf_no_ris", "zf_wf", "method2")
    }
    # every number in the summary is the mean of its rows
    for s in summary:
        vals = [float(r["sum_rate"]) for r in rows if r["scheme"] == s["scheme"] and float(r["distance_m"]) == s["distance_m"]]
        assert s["mean_sum_rate"] == pytest.approx(sum(vals) / len(vals))
        assert s["ci95_sum_rate"] == pytest.approx(ci95(vals))
    # farther users -> lower throughput for the direct-link ZF benchmark
    by = {(s["distance_m"], s["scheme"]): s["mean_throughput_gbps"] for s in summary}
    assert by[(8.0, "zf_no_ris")] < by[(4.0, "zf_no_ris")]
    assert (tmp_path / "config.yaml").exists() and (tmp_path / "run_info.json").exists()
    assert result["out_dir"] == str(tmp_path)


def test_same_seed_same_channels_and_rates_match_the_solver(tmp_path):
    cfg = compose_eval(["scenario=iid", "hop=1", "users=3", "antennas=4", "ris_elements=4"])
    scenario = scenario_from_cfg(cfg.scenario)
    a = held_out_channels(scenario, 5, seed=7, device="cpu")
    b = held_out_channels(scenario, 5, seed=7, device="cpu")
    assert torch.equal(a.w, b.w) and torch.equal(a.H[0], b.H[0])
    rows = run_schemes(a, ["zf_wf"], power=1000.0, bandwidth_hz=1e9)
    direct = solve("zf_wf", a, power=1000.0).sum_rate
    assert [r["sum_rate"] for r in rows] == pytest.approx(direct.tolist(), rel=1e-5)
    assert rows[0]["throughput_gbps"] == pytest.approx(rows[0]["sum_rate"])  # 1 GHz bandwidth
    (s,) = summarize(rows)
    assert s["n"] == 5


def run_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "ris_thz.evaluate", *args], capture_output=True, text=True, timeout=120,
        env={"WANDB_MODE": "disabled", "PATH": "/usr/bin:/bin", "HYDRA_FULL_ERROR": "0"},
    )


def test_cli_bad_input_is_one_line_error_without_traceback(tmp_path):
    proc = run_cli("users=9", "antennas=8", "schemes=[zf_no_ris]", "num_channels=2", f"out_dir={tmp_path}")
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith("error: users")
    proc = run_cli("schemes=[nope]", "num_channels=2", f"out_dir={tmp_path}")
    assert proc.returncode == 2 and "nope" in proc.stderr and "ao" in proc.stderr  # lists the known ones


def test_ddpg_scheme_loads_a_training_run_and_is_evaluated_on_the_same_channels(tmp_path):
    from ris_thz.train import run

    small = ["+experiment=iid_literature", "users=2", "antennas=2", "ris_elements=2"]
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        train_cfg = compose("train", overrides=["agent=ddpg", *small, "budget=smoke", "network=small", "num_envs=4",
                                                "eval_schemes=[]", "env.norm_samples=32"])
    run(train_cfg, tmp_path / "train", progress=False)
    cfg = compose_eval([*small, "num_channels=4", "schemes=[zf_wf,ddpg]", f"checkpoint={tmp_path / 'train'}"])
    result = evaluate(cfg, tmp_path / "eval")
    by = {s["scheme"]: s for s in result["summary"]}
    assert set(by) == {"zf_wf", "ddpg_heldout"} and by["ddpg_heldout"]["n"] == 4
    assert all(math.isfinite(r["sum_rate"]) and r["sum_rate"] > 0 for r in result["rows"])
    with pytest.raises(ValueError, match="checkpoint"):
        evaluate(compose_eval([*small, "num_channels=2", "schemes=[ddpg]"]), tmp_path / "eval2")


def test_the_sumrate_gnn_checkpoint_loads_in_evaluate_and_matches_its_single_action(tmp_path):
    """Every agent's checkpoint loads in ``evaluate checkpoint=`` (ddpg and td3 are tested beside): the critic-free
    learner with the GNN, evaluated on the training run's own held-out channels, gives its summary's number."""
    from ris_thz.train import run

    small = ["scenario=paper_aperture", "hop=1", "users=2", "antennas=4", "ris_elements=8"]
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        train_cfg = compose("train", overrides=[*small, "agent=sumrate", "network=gnn", "network.hidden=16",
                                                "budget=smoke", "num_envs=4", "eval_schemes=[]",
                                                "budget.eval_refine_steps=1", "budget.eval_polish_iters=0"])
    summary = run(train_cfg, tmp_path / "train", progress=False)
    cfg = compose_eval([*small, "num_channels=8", "seed=10000", "schemes=[zf_wf,policy]",
                        f"checkpoint={tmp_path / 'train'}"])  # seed 0 + eval_seed_offset: the run's held-out set
    by = {s["scheme"]: s for s in evaluate(cfg, tmp_path / "eval")["summary"]}
    assert set(by) == {"zf_wf", "sumrate_heldout"} and by["sumrate_heldout"]["n"] == 8
    assert abs(by["sumrate_heldout"]["mean_sum_rate"] - summary["policy_single_action"]["mean_sum_rate"]) < 1e-5


def test_the_default_schemes_follow_the_scenario_kind(tmp_path):
    """``schemes`` unset: the chain's solvers on a chain, the network's on ``scenario.kind=network`` (where the
    chain's are refused), so the plain ``evaluate scenario=paper_network`` runs; a given list wins."""
    from ris_thz.beamforming.routing import NETWORK_DEFAULT_SCHEMES
    from ris_thz.config import CHAIN_SCHEMES

    assert list(compose_eval([]).schemes) == list(CHAIN_SCHEMES)
    assert list(compose_eval(["scenario=paper_network", "schemes=[route]"]).schemes) == ["route"]
    cfg = compose_eval(["scenario=paper_network", "num_channels=1", "users=2", "antennas=4", "ris_elements=16",
                        "+solver_options.route.refine_iters=5", "+solver_options.fixed_chain.refine_iters=5"])
    assert list(cfg.schemes) == list(NETWORK_DEFAULT_SCHEMES)
    evaluate(cfg, tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())["summary"]
    assert sorted(s["scheme"] for s in summary) == sorted(NETWORK_DEFAULT_SCHEMES)
