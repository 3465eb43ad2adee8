"""Optuna search through Hydra's sweeper (``+hpo=learner``, the ``hpo`` extra; skipped without it): every trial is a
training job whose return value is its objective, the study lives in the sweep dir, a killed search resumes with
the trials still missing (the killed trial's parameters first), a failed job is a failed trial and the search goes
on, and the sweep dir gets ``sweep_summary.csv`` with each trial's parameters and value and ``hpo_report.md``."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from omegaconf import OmegaConf

optuna = pytest.importorskip("optuna")
pytest.importorskip("hydra_plugins.hydra_optuna_sweeper")

from ris_thz.evaluation.summary import objective_value  # noqa: E402
from ris_thz.rundir import EXIT_SWEEP_FAILED  # noqa: E402

# tiny jobs (a couple of seconds each); the preset's ranges of lr and the precoder stay, the others shrink
TINY = ["budget=smoke", "hop=1", "users=2", "antennas=2", "ris_elements=4", "budget.episodes=1",
        "budget.episode_steps=4", "budget.init_random_frames=0", "budget.eval_channels=4",
        "budget.eval_refine_steps=1", "budget.eval_polish_iters=0", "eval_schemes=[zf_wf]", "network.hidden=8",
        "network.layers=1", "network.user_chains=1", "network.select_chains=1", "network.rate_steps=1",
        "num_envs=choice(2,4)", "network.refine_steps=int(interval(1,2))"]


def _search(sweep_dir: Path, *extra: str) -> subprocess.Popen:
    env = dict(os.environ, WANDB_MODE="disabled", OMP_NUM_THREADS="1")
    return subprocess.Popen([sys.executable, "-m", "ris_thz.train", "-m", "+hpo=learner", *TINY, *extra,
                             f"hydra.sweep.dir={sweep_dir}"], cwd=sweep_dir.parent, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, start_new_session=True)


def _study(sweep_dir: Path):
    return optuna.load_study(study_name="learner", storage=f"sqlite:///{sweep_dir}/optuna.db")


def _rows(sweep_dir: Path) -> list[dict]:
    with open(sweep_dir / "sweep_summary.csv") as f:
        return list(csv.DictReader(f))


def _running_job(sweep_dir: Path, after: int) -> Path | None:
    """A job dir that is running (made, no result yet) once ``after`` jobs have their summary.json."""
    if len(list(sweep_dir.glob("*/summary.json"))) < after:
        return None
    for d in sweep_dir.glob("*/run_info.json"):  # the run has started
        job = d.parent
        if not (job / "summary.json").exists() and not (job / "failed.json").exists():
            return job
    return None


@pytest.fixture(scope="module")
def searches(tmp_path_factory):
    """Both searches of this module side by side (2 cores): {name: (sweep dir, rc, stderr, extra)}.
    ``resumed``: 4 trials, SIGKILLed (the whole process group) while its third job runs, then rerun;
    ``failing``: 3 trials over ``seed``, the first queued with seed=-1 (a rejected job)."""
    resumed = tmp_path_factory.mktemp("hpo_resumed") / "sweep"
    failing = tmp_path_factory.mktemp("hpo_failing") / "sweep"
    resumed.mkdir()
    failing.mkdir()
    seed_space = ["seed=choice(-1,0,1)"]
    study = optuna.create_study(study_name="learner", storage=f"sqlite:///{failing}/optuna.db",
                                direction="maximize")
    study.enqueue_trial({"seed": -1})
    first = _search(resumed, "hydra.sweeper.n_trials=4")
    second = _search(failing, "hydra.sweeper.n_trials=3", *seed_space)
    deadline, killed = time.time() + 300, None
    while time.time() < deadline and first.poll() is None:
        killed = _running_job(resumed, after=2)
        if killed is not None:
            os.killpg(first.pid, signal.SIGKILL)
            break
        time.sleep(0.05)
    first.communicate(timeout=60)
    assert killed is not None, "the search ended before its third job could be killed"
    before = [(t.number, t.state.name, dict(t.params)) for t in _study(resumed).get_trials()]
    again = _search(resumed, "hydra.sweeper.n_trials=4")
    out = {}
    for name, (d, proc) in {"resumed": (resumed, again), "failing": (failing, second)}.items():
        _, err = proc.communicate(timeout=400)
        out[name] = (d, proc.returncode, err)
    out["killed"] = (killed, before)
    return out


def test_a_killed_search_resumes_with_the_missing_trials(searches):
    sweep_dir, rc, err = searches["resumed"]
    killed, before = searches["killed"]
    assert rc == 0, err[-3000:]
    running = [(n, p) for n, s, p in before if s == "RUNNING"]
    assert len(running) == 1 and sum(s == "COMPLETE" for _, s, _ in before) >= 2, before
    stale, stale_params = running[0]
    assert killed.name.startswith(f"{stale}_")  # job n is trial n
    assert json.loads((killed / "failed.json").read_text())["status"] == "requeued"
    trials = _study(sweep_dir).get_trials()
    assert trials[stale].state.name == "FAIL"  # the killed trial ...
    requeued = trials[stale + 1]
    assert requeued.params == stale_params and requeued.state.name == "COMPLETE"  # ... runs again first
    assert sum(t.state.name == "COMPLETE" for t in trials) == 4  # n_trials is the search's total
    assert len(trials) == 5 and "study learner continues" in err
    record = json.loads((sweep_dir / "hpo.json").read_text())
    assert record["first_trial_this_session"] == stale + 1 and record["sampler_seed"] == 0 + stale + 1

    rows = {int(r["job"].split("_", 1)[0]): r for r in _rows(sweep_dir)}
    assert sorted(rows) == [t.number for t in trials]  # one row per job, job n = trial n
    for t in trials:
        row = rows[t.number]
        assert int(row["trial"]) == t.number and row["trial_state"] == t.state.name
        assert row["status"] == ("ok" if t.state.name == "COMPLETE" else "requeued")
        if t.state.name != "COMPLETE":
            continue
        job = sweep_dir / row["job"]
        summary = json.loads((job / "summary.json").read_text())
        assert float(row["value"]) == pytest.approx(t.value, rel=1e-12)
        assert t.value == pytest.approx(objective_value(summary, "ratio"), rel=1e-12)  # the job's return value
        cfg = OmegaConf.load(job / "config.yaml")
        assert float(row["param:lr"]) == pytest.approx(cfg.lr) == pytest.approx(t.params["lr"])
        assert int(row["param:num_envs"]) == cfg.num_envs == t.params["num_envs"]
        assert row["param:agent.env_overrides.phases_precoder"] == cfg.agent.env_overrides.phases_precoder

    best = max((t for t in trials if t.state.name == "COMPLETE"), key=lambda t: t.value)
    report = (sweep_dir / "hpo_report.md").read_text()
    assert f"Trial {best.number} (job dir `{rows[best.number]['job']}`): **ratio = {best.value:.6g}**" in report
    assert "## Parameter importances" in report and "![ratio vs trial](hpo_trials.png)" in report
    assert (sweep_dir / "hpo_trials.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_failed_trial_does_not_stop_the_search(searches):
    sweep_dir, rc, err = searches["failing"]
    assert rc == EXIT_SWEEP_FAILED, err[-3000:]  # the search finished; one job did not
    trials = _study(sweep_dir).get_trials()
    assert len(trials) == 3 and trials[0].params["seed"] == -1 and trials[0].state.name == "FAIL"
    rows = _rows(sweep_dir)
    assert rows[0]["status"] == "rejected" and rows[0]["error"].startswith("seed:") and rows[0]["value"] == ""
    for t, row in zip(trials, rows):  # a job's status and its trial's state agree
        assert (row["status"] == "ok") == (t.state.name == "COMPLETE"), (row, t)
        assert int(row["param:seed"]) == t.params["seed"]
