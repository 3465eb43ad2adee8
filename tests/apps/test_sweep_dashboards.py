"""Dashboards over a sweep: with ``logger=tensorboard`` every job of a multirun is one row of TensorBoard's HParams
view (its swept parameters and final metrics, read back here from the event files); with ``logger=wandb``
(offline) the jobs share a wandb group, the sweep dir, and a run of that group holds the sweep summary table."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from ris_thz.evaluation.summary import objective_value

SMALL = ["agent=ddpg", "+experiment=iid_literature", "budget=smoke", "network=small", "eval_schemes=[zf_wf]",
         "num_envs=4", "budget.episodes=1"]


def _sweep(sweep_dir: Path, *args: str, **env: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "ris_thz.train", "-m", *SMALL, *args,
                             f"hydra.sweep.dir={sweep_dir}"], cwd=sweep_dir.parent, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "OMP_NUM_THREADS": "1", **env})


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory):
    """A 4-job TensorBoard sweep and a 2-job wandb sweep, side by side: {name: (sweep dir, rc, stderr)}."""
    procs = {}
    if importlib.util.find_spec("tensorboard") is not None:  # the tensorboard extra
        d = tmp_path_factory.mktemp("tb") / "sweep"
        procs["tensorboard"] = (d, _sweep(d, "logger=tensorboard", "lr=1e-3,1e-4", "seed=0,1",
                                          WANDB_MODE="disabled"))
    d = tmp_path_factory.mktemp("wandb") / "sweep"
    procs["wandb"] = (d, _sweep(d, "logger=wandb", "seed=0,1", WANDB_MODE="offline",
                                WANDB_DIR=str(d.parent / "wandb"), WANDB_CACHE_DIR=str(d.parent / "cache"),
                                WANDB_CONFIG_DIR=str(d.parent / "config")))
    out = {}
    for name, (d, proc) in procs.items():
        _, err = proc.communicate(timeout=400)
        out[name] = (d, proc.returncode, err)
    return out


def _hparams_row(job: Path) -> tuple[dict, dict]:
    """(parameters, {metric tag: value}) of a job's HParams session, read from its event files."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    from tensorboard.plugins.hparams import plugin_data_pb2

    acc = EventAccumulator(str(job / "tensorboard"))
    acc.Reload()
    content = acc.PluginTagToContent("hparams")
    start = plugin_data_pb2.HParamsPluginData.FromString(content["_hparams_/session_start_info"])
    params = {k: getattr(v, v.WhichOneof("kind")) for k, v in start.session_start_info.hparams.items()}
    experiment = plugin_data_pb2.HParamsPluginData.FromString(content["_hparams_/experiment"]).experiment
    metrics = {m.name.tag: acc.Scalars(m.name.tag)[-1].value for m in experiment.metric_infos}
    return params, metrics


def test_every_job_of_a_sweep_is_a_row_of_the_hparams_view(sweeps):
    if "tensorboard" not in sweeps:
        pytest.skip("tensorboard not installed")
    sweep_dir, rc, err = sweeps["tensorboard"]
    assert rc == 0, err[-3000:]
    jobs = sorted(p.parent for p in sweep_dir.glob("*/summary.json"))
    assert len(jobs) == 4
    seen = set()
    for job in jobs:
        params, metrics = _hparams_row(job)
        cfg = OmegaConf.load(job / "config.yaml")
        assert params["lr"] == pytest.approx(cfg.lr) and params["seed"] == cfg.seed  # the swept keys
        assert params["agent.name"] == "ddpg" and params["network.name"] == "small"
        assert params["experiment"] == "iid_literature"  # a group added on the command line: its choice
        summary = json.loads((job / "summary.json").read_text())
        assert metrics["hparams/objective"] == pytest.approx(objective_value(summary, "ratio"), rel=1e-6)
        assert metrics["hparams/single_action_sum_rate"] == pytest.approx(
            summary["policy_single_action"]["mean_sum_rate"], rel=1e-6)
        seen.add((params["lr"], params["seed"]))
    assert len(seen) == 4  # four jobs, four distinct rows


def _wandb_runs(wandb_dir: Path) -> list[tuple[Path, bytes]]:
    return [(run, next(run.glob("*.wandb")).read_bytes()) for run in sorted(wandb_dir.glob("wandb/offline-run-*"))]


def test_wandb_groups_the_jobs_of_a_sweep_and_logs_its_summary(sweeps):
    sweep_dir, rc, err = sweeps["wandb"]
    assert rc == 0, err[-3000:]
    runs = _wandb_runs(sweep_dir.parent / "wandb")
    group = str(sweep_dir).encode()
    assert len(runs) == 3 and all(group in data for _, data in runs)  # 2 jobs + the summary, one group
    jobs = [data for _, data in runs if b"sweep_summary" not in data]
    assert len(jobs) == 2
    summary_run = next(d for d, data in runs if b"sweep_summary" in data)
    table = json.loads(next(summary_run.glob("files/media/table/sweep_summary_*.table.json")).read_text())
    job_col = table["columns"].index("job")
    assert sorted(row[job_col] for row in table["data"]) == sorted(p.parent.name for p in
                                                                    sweep_dir.glob("*/summary.json"))
