"""Hydra multirun through the launchers a user runs locally (submitit_local stands in for SLURM)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from omegaconf import OmegaConf

REPO = Path(__file__).resolve().parent.parent
SMALL = ["+experiment=iid_literature", "budget=smoke", "network=small", "eval_schemes=[zf_wf]", "num_envs=4"]


@pytest.mark.parametrize("launcher", ["local", "parallel"])  # submitit_local, joblib
def test_multirun_launcher_runs_every_job(tmp_path, launcher):
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher" if launcher == "local" else "hydra_plugins.hydra_joblib_launcher")
    env = dict(os.environ, WANDB_MODE="disabled")
    proc = subprocess.run(
        [sys.executable, "-m", "ris_thz.train", "-m", f"hydra/launcher={launcher}", *SMALL, "seed=0,1",
         f"hydra.sweep.dir={tmp_path}"],
        cwd=tmp_path, capture_output=True, text=True, timeout=240, env=env,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    summaries = sorted(tmp_path.glob("*/summary.json"))
    assert len(summaries) == 2
    seeds = {OmegaConf.load(p.parent / "config.yaml").seed for p in summaries}
    assert seeds == {0, 1}  # one job per sweep point, each with its resolved config beside its results
    for path in summaries:
        assert "ddpg_heldout" in json.loads(path.read_text())["schemes"]
