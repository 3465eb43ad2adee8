"""Hydra multirun through every launcher a user runs locally (submitit_local stands in for SLURM): a rejected
job is recorded in its dir, the other jobs run, and the sweep dir gets ``sweep_summary.csv`` / ``.json``."""

import csv
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from ris_thz.rundir import record_failed_job
from ris_thz.sweep import EXIT_SWEEP_FAILED, job_row, key_metrics, write_sweep_summary

REPO = Path(__file__).resolve().parents[2]
SMALL = ["agent=ddpg", "+experiment=iid_literature", "budget=smoke", "network=small", "eval_schemes=[zf_wf]", "num_envs=4"]
PLUGIN = {"local": "hydra_plugins.hydra_submitit_launcher", "parallel": "hydra_plugins.hydra_joblib_launcher"}


def _start(tmp_path: Path, module: str, *args: str) -> subprocess.Popen:
    env = dict(os.environ, WANDB_MODE="disabled")
    return subprocess.Popen([sys.executable, "-m", module, "-m", *args, f"hydra.sweep.dir={tmp_path}"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


LAUNCHERS = ["basic", "local", "parallel"]  # Hydra's own, submitit_local, joblib


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory):
    """Every sweep of this module, started at once (the 2 cores run them side by side): per launcher a train
    sweep whose job 0 is rejected (seed < 0), and an evaluate sweep of good jobs. {name: (dir, rc, stderr)}."""
    procs = {}
    for launcher in LAUNCHERS:
        if launcher in PLUGIN and importlib.util.find_spec(PLUGIN[launcher]) is None:
            continue
        d = tmp_path_factory.mktemp(f"sweep_{launcher}")
        chosen = [] if launcher == "basic" else [f"hydra/launcher={launcher}"]
        procs[launcher] = (d, _start(d, "ris_thz.train", *chosen, *SMALL, "seed=-1,0"))
    d = tmp_path_factory.mktemp("sweep_evaluate")
    procs["evaluate"] = (d, _start(d, "ris_thz.evaluate", "scenario=iid", "schemes=[zf_wf]", "num_channels=4",
                                   "seed=0,1"))
    out = {}
    for name, (d, proc) in procs.items():
        _, err = proc.communicate(timeout=400)
        out[name] = (d, proc.returncode, err)
    return out


@pytest.mark.parametrize("launcher", LAUNCHERS)
def test_a_rejected_job_does_not_stop_the_sweep(sweeps, launcher):
    if launcher not in sweeps:
        pytest.skip(f"{PLUGIN[launcher]} not installed")
    tmp_path, returncode, stderr = sweeps[launcher]
    assert returncode == EXIT_SWEEP_FAILED, stderr[-2000:]
    if launcher == "basic":  # submitit keeps a job's stderr in the sweep dir's .submitit/ logs
        assert "error: seed: must be an integer in [0, 2**63 - 1], got -1" in stderr
    assert "sweep: 2 jobs (1 ok, 1 rejected)" in stderr

    summaries = sorted(tmp_path.glob("*/summary.json"))
    assert len(summaries) == 1  # the valid job ran to the end, with its resolved config beside its results
    assert OmegaConf.load(summaries[0].parent / "config.yaml").seed == 0
    assert "ddpg_heldout" in json.loads(summaries[0].read_text())["schemes"]
    failed = json.loads(next(tmp_path.glob("0_*/failed.json")).read_text())
    assert failed["status"] == "rejected" and failed["exit_code"] == 2 and failed["error"].startswith("seed:")

    with open(tmp_path / "sweep_summary.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["status"] for r in rows] == ["rejected", "ok"]  # job-number order, one row per job
    assert rows[0]["overrides"].endswith("seed=-1") and rows[1]["overrides"].endswith("seed=0")
    assert float(rows[1]["single_action_sum_rate"]) > 0 and rows[0]["single_action_sum_rate"] == ""
    assert json.loads((tmp_path / "sweep_summary.json").read_text())["counts"] == {"rejected": 1, "ok": 1}


def test_a_sweep_of_good_jobs_exits_zero(sweeps):
    tmp_path, returncode, stderr = sweeps["evaluate"]
    assert returncode == 0, stderr[-2000:]
    with open(tmp_path / "sweep_summary.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["status"] for r in rows] == ["ok", "ok"]
    assert all(float(r["zf_wf_mean_sum_rate"]) > 0 for r in rows)
    assert rows[0]["zf_wf_mean_sum_rate"] != rows[1]["zf_wf_mean_sum_rate"]  # two seeds, two channel sets


def _job(tmp_path: Path, name: str, overrides: list[str]) -> Path:
    d = tmp_path / name
    (d / ".hydra").mkdir(parents=True)
    OmegaConf.save(OmegaConf.create(overrides), d / ".hydra" / "overrides.yaml")
    return d


def test_summary_rows_for_crashed_diverged_and_missing_jobs(tmp_path):
    crashed = _job(tmp_path, "0_a", ["users=4"])
    try:
        raise RuntimeError("boom")
    except RuntimeError as err:
        record_failed_job(crashed, err, 1, "RuntimeError: boom")
    diverged = _job(tmp_path, "1_b", ["lr=1e6"])
    (diverged / "failed.json").write_text(json.dumps({"step": 7, "message": "loss_actor is nan"}))
    record_failed_job(diverged, RuntimeError("x"), 3, "step 7: loss_actor is nan")
    _job(tmp_path, "10_c", ["users=8"])  # never finished (a killed process): no summary, no failed.json
    result = write_sweep_summary(tmp_path)
    rows = result["rows"]
    assert [r["job"] for r in rows] == ["0_a", "1_b", "10_c"]  # numeric job order, not 0, 10, 1
    assert [r["status"] for r in rows] == ["crashed", "diverged", "missing"]
    record = json.loads((crashed / "failed.json").read_text())
    assert "RuntimeError: boom" in record["traceback"] and record["exit_code"] == 1
    assert json.loads((diverged / "failed.json").read_text())["step"] == 7  # the guard's record is kept
    assert job_row(crashed)["overrides"] == "users=4"


def test_key_metrics_of_a_training_summary():
    summary = {"label": "ddpg_heldout", "schemes": {"ddpg_heldout": {"mean_sum_rate": 2.0}, "ao": {"mean_sum_rate": 2.5}},
               "policy_single_action": {"mean_sum_rate": 1.5, "ratio_to": {"ao": 0.6}},
               "ratio_to_best_classical": 0.8, "theta_one": {"ratio": 3.0}, "train": {"seconds_this_session": 4.0}}
    assert key_metrics(summary) == {"mean_sum_rate": 2.0, "single_action_sum_rate": 1.5,
                                    "single_action_ratio_to_ao": 0.6, "ratio_to_best_classical": 0.8,
                                    "ratio_to_theta_one": 3.0, "train_seconds": 4.0}
