"""The sweep on a cluster, only the launcher key changed: ``hydra/launcher=ray`` against a local Ray instance this
test starts (skipped without the ``ray`` extra) gives the basic launcher's results for the same seeds and isolates
a bad job; ``hydra/launcher=slurm`` renders a valid ``sbatch`` job array from ``conf/hydra/launcher/slurm.yaml``
(no cluster: the submission is caught where submitit would call ``sbatch``)."""

from __future__ import annotations

import csv
import json
import logging
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from omegaconf import OmegaConf

from ris_thz.config import CONF_DIR
from ris_thz.rundir import EXIT_SWEEP_FAILED

SMALL = ["agent=ddpg", "+experiment=iid_literature", "budget=smoke", "network=small", "eval_schemes=[zf_wf]",
         "num_envs=4", "budget.episodes=1"]
SEEDS = [0, 1, 2, 3]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


RAY_ENV = {"RAY_AUTH_MODE": "disabled"}  # a loopback test cluster: no token (Ray's default asks for one)


def _sweep(sweep_dir: Path, *args: str) -> subprocess.Popen:
    env = dict(os.environ, WANDB_MODE="disabled", OMP_NUM_THREADS="1", **RAY_ENV)
    return subprocess.Popen([sys.executable, "-m", "ris_thz.train", "-m", *SMALL, *args,
                             f"hydra.sweep.dir={sweep_dir}"], cwd=sweep_dir.parent, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)


def _results(sweep_dir: Path) -> dict[int, dict]:
    """seed -> the numbers of that job's summary.json a seeded run fixes."""
    out = {}
    for path in sweep_dir.glob("*/summary.json"):
        summary = json.loads(path.read_text())
        seed = OmegaConf.load(path.parent / "config.yaml").seed
        out[seed] = {"schemes": {k: v["mean_sum_rate"] for k, v in summary["schemes"].items()},
                     "single": summary["policy_single_action"]["mean_sum_rate"]}
    return out


@pytest.fixture(scope="module")
def ray_head():
    """A local Ray head (``ray start --head --block``, its own temp dir and port), stopped by its PID after."""
    pytest.importorskip("ray")
    pytest.importorskip("hydra_plugins.hydra_ray_launcher")
    exe = Path(sys.executable).with_name("ray")
    if not exe.exists():
        pytest.skip("the ray executable is not beside this python")
    port = _free_port()
    temp = tempfile.mkdtemp(prefix="rt", dir="/tmp")  # short: Ray's unix sockets live under it
    env = dict(os.environ, WANDB_MODE="disabled", OMP_NUM_THREADS="1", RAY_USAGE_STATS_ENABLED="0", **RAY_ENV)
    proc = subprocess.Popen([str(exe), "start", "--head", "--block", f"--port={port}", "--num-cpus=2",
                             "--include-dashboard=false", f"--temp-dir={temp}", "--disable-usage-stats"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
                            start_new_session=True)
    lines = []
    for line in proc.stdout:  # until the head is up (or the process ends)
        lines.append(line)
        if "Ray runtime started" in line:
            break
    if proc.poll() is not None:
        pytest.fail("ray start failed:\n" + "".join(lines[-30:]))
    try:
        yield f"127.0.0.1:{port}"
    finally:
        proc.send_signal(signal.SIGTERM)  # --block: stopping it stops the processes it started
        try:
            proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)
        shutil.rmtree(temp, ignore_errors=True)


def test_ray_gives_the_basic_launchers_results_and_isolates_a_bad_job(ray_head, tmp_path):
    (tmp_path / "ray").mkdir()
    (tmp_path / "basic").mkdir()
    seeds = ",".join(str(s) for s in SEEDS)
    ray = _sweep(tmp_path / "ray" / "sweep", "hydra/launcher=ray_cluster", f"hydra.launcher.ray.init.address={ray_head}",
                 f"seed=-1,{seeds}")
    basic = _sweep(tmp_path / "basic" / "sweep", f"seed={seeds}")
    _, ray_err = ray.communicate(timeout=500)
    _, basic_err = basic.communicate(timeout=500)
    assert basic.returncode == 0, basic_err[-3000:]
    assert ray.returncode == EXIT_SWEEP_FAILED, ray_err[-3000:]  # the sweep finished; its bad job did not
    with open(tmp_path / "ray" / "sweep" / "sweep_summary.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["status"] for r in rows] == ["rejected", "ok", "ok", "ok", "ok"]
    assert rows[0]["error"].startswith("seed:")
    ray_results, basic_results = _results(tmp_path / "ray" / "sweep"), _results(tmp_path / "basic" / "sweep")
    assert sorted(ray_results) == SEEDS
    assert ray_results == basic_results  # same seeds, same numbers, whichever launcher ran them
    assert len({r["single"] for r in ray_results.values()}) == len(SEEDS)  # four seeds, four results


def test_the_slurm_config_renders_a_valid_job_array(tmp_path, monkeypatch):
    submitit = pytest.importorskip("submitit")
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    from hydra import compose, initialize_config_dir
    from hydra_plugins.hydra_submitit_launcher.submitit_launcher import SlurmLauncher
    from submitit.core.utils import DelayedSubmission

    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        cfg = compose("train", overrides=["hydra/launcher=slurm", "hydra.launcher.partition=gpu",
                                          "hydra.launcher.account=proj", f"hydra.sweep.dir={tmp_path}",
                                          "hydra.launcher.setup=['source .venv/bin/activate']"],
                      return_hydra_config=True)
    params = OmegaConf.to_container(cfg.hydra.launcher, resolve=True)
    assert params.pop("_target_").endswith("SlurmLauncher")
    launcher = SlurmLauncher(**params)
    launcher.setup(hydra_context=None, task_function=print, config=cfg)
    # the launcher logs through the root logger: an earlier in-process run in this worker may have left a file
    # handler on it whose directory pytest has removed since
    monkeypatch.setattr(logging.getLogger(), "handlers", [])

    class Rendered(Exception):
        pass

    rendered = {}

    def submit(self, command):  # where submitit would write the script and call sbatch
        rendered["script"] = self._make_submission_file_text(command, "uid")
        raise Rendered

    monkeypatch.setattr(submitit.SlurmExecutor, "_submit_command", submit)
    fake = tmp_path / "bin"  # submitit looks for srun before it builds a SLURM executor; this one never runs
    fake.mkdir()
    (fake / "srun").write_text("#!/bin/sh\nexit 1\n")
    (fake / "srun").chmod(0o755)
    monkeypatch.setenv("PATH", f"{fake}{os.pathsep}{os.environ['PATH']}")
    with pytest.raises(Rendered):
        launcher.launch([["seed=0"], ["seed=1"], ["seed=2"]], initial_job_idx=0)
    script = rendered["script"]
    flags = [line for line in script.splitlines() if line.startswith("#SBATCH")]
    for flag in ("--partition=gpu", "--account=proj", "--gpus-per-node=1", "--cpus-per-task=8", "--mem=32GB",
                 "--time=1440", "--nodes=1", "--ntasks-per-node=1", "--array=0-2%3"):  # %: min(jobs, 64) at once
        assert f"#SBATCH {flag}" in flags, (flag, flags)
    folder = tmp_path / ".submitit"
    assert any(f.startswith(f"#SBATCH --output={folder}/%A_%a/") and f.endswith("_log.out") for f in flags), flags
    assert "source .venv/bin/activate" in script
    assert f"-u -m submitit.core._submit {folder}/%j" in script and sys.executable in script
    assert subprocess.run(["bash", "-n"], input=script, text=True).returncode == 0  # valid shell
    pickles = sorted(folder.glob("*.pkl"))  # beside the per-job folders until sbatch gives the ids
    assert len(pickles) == 3  # one pickled job per array task: the launcher with the job's overrides
    overrides = sorted(DelayedSubmission.load(p).args[0] for p in pickles)
    assert overrides == [["seed=0"], ["seed=1"], ["seed=2"]]


@pytest.mark.parametrize("option, extra", [("hydra/sweeper/optuna", "hpo"), ("hydra/launcher/ray", "ray")])
def test_an_uninstalled_plugin_names_its_extra(option, extra):
    """``+hpo=learner`` or ``hydra/launcher=ray`` without the plugin: one line naming the extra to install."""
    from hydra.errors import MissingConfigException

    from ris_thz.rundir import hydra_error_line

    group, _, name = option.rpartition("/")
    err = MissingConfigException(f"Could not find '{option}'", missing_cfg_file=option, options=["basic"])
    assert hydra_error_line(err) == (f"{group}: no option '{name}'; available: basic "
                                     f"(a Hydra plugin: pip install 'ris_thz[{extra}]')")
