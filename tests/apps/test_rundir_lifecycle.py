"""A run dir belongs to one run, every way a job ends is recorded, resources are
checked before a run starts. Tiny smoke configs; the subprocess cases start side by side."""

from __future__ import annotations

import csv
import json
import os
import resource
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import torch
from hydra.experimental.callback import Callback

from ris_thz.rundir import FAILED_NAME, FIGURES_MARKERS, LOCK_NAME, RunDirLock, held_run

from cli import assert_one_line_error, cli_inprocess, error_lines

REPO = Path(__file__).resolve().parents[2]
TINY = ["agent=ddpg", "scenario=iid", "hop=1", "users=2", "antennas=2", "ris_elements=2", "budget=smoke",
        "budget.num_threads=1", "num_envs=4", "budget.episodes=1", "budget.episode_steps=4",
        "budget.eval_refine_steps=2", "budget.eval_channels=4", "budget.eval_polish_iters=0", "eval_schemes=[zf_wf]",
        "env.norm_samples=16", "logger.log_interval=1", "budget.init_random_frames=4", "network.actor_hidden=[8,8]",
        "network.critic_hidden=[8,8]", "agent.batch_size=4"]


def _env(**extra) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "HYDRA_FULL_ERROR"}
    env.update(WANDB_MODE="disabled", OMP_NUM_THREADS="1", PYTHONHASHSEED="0", **extra)
    return env


def _popen(module: str, *args: str, env: dict | None = None, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", module, *args], cwd=REPO, env=env or _env(), text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kw)


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


# ---- 1. a run dir belongs to one run -----------------------------------------------------------------------
def test_a_run_dir_belongs_to_one_run(tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    dead = _dead_pid()  # a lock left by a killed run: stale, taken over with a warning
    (run_dir / LOCK_NAME).write_text(json.dumps({"pid": dead, "host": os.uname().nodename}))
    code, err = cli_inprocess("ris_thz.train", *TINY, f"out_dir={run_dir}", hydra_dir=tmp_path / "h1")
    assert code == 0, err
    assert f"stale lock {run_dir / LOCK_NAME} of pid {dead}" in err and not (run_dir / LOCK_NAME).exists()
    before = {p.name: p.read_bytes() for p in run_dir.iterdir()}

    # a second run into the finished run's dir: refused, nothing changed
    code, err = cli_inprocess("ris_thz.train", *TINY, "seed=7", f"out_dir={run_dir}", hydra_dir=tmp_path / "h2")
    line = assert_one_line_error(code, err, "out_dir", "already holds a finished run (summary.json)")
    assert "overwrite=true" in line and "new out_dir" in line
    code, err = cli_inprocess("ris_thz.evaluate", "num_channels=2", "schemes=[zf_wf]", f"out_dir={run_dir}",
                              hydra_dir=tmp_path / "h3")  # evaluate into a training run's dir: the same
    assert_one_line_error(code, err, "out_dir", "already holds a finished run")
    assert {p.name: p.read_bytes() for p in run_dir.iterdir()} == before

    # a running run's lock refuses a second run, overwrite=true or not
    lock = RunDirLock(run_dir).acquire()
    try:
        code, err = cli_inprocess("ris_thz.train", *TINY, "overwrite=true", f"out_dir={run_dir}",
                                  hydra_dir=tmp_path / "h5")
    finally:
        lock.release()
    assert_one_line_error(code, err, "out_dir", f"is in use by a running run (pid {os.getpid()}")
    assert {p.name: p.read_bytes() for p in run_dir.iterdir()} == before

    # overwrite=true: the dir holds the new run only (no "resumed" entry, the new seed)
    code, err = cli_inprocess("ris_thz.train", *TINY, "seed=7", "overwrite=true", f"out_dir={run_dir}",
                              hydra_dir=tmp_path / "h6")
    assert code == 0, err
    info = json.loads((run_dir / "run_info.json").read_text())
    assert "resumed" not in info and "seed=7" in info["argv"]
    assert torch.load(run_dir / "checkpoint.pt", weights_only=True)["config"]["seed"] == 7
    assert not (run_dir / LOCK_NAME).exists()

    # checkpoint provenance: evaluated under another scenario than it was trained on -> a warning naming keys
    code, err = cli_inprocess("ris_thz.evaluate", "scenario=iid", "hop=1", "users=2", "antennas=2",
                              "ris_elements=2", "scenario.snr_db=20", "num_channels=2", "schemes=[zf_wf,ddpg]",
                              f"checkpoint={run_dir}", f"out_dir={tmp_path / 'eval'}", hydra_dir=tmp_path / "h7")
    assert code == 0, err
    (line,) = [l for l in err.splitlines() if l.startswith("warning: checkpoint:")]
    assert "trained on another scenario: scenario.snr_db=30.0 (here 20.0)" in line


def test_a_killed_run_is_refused_with_resume_named(tmp_path):
    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "checkpoint.pt").write_bytes(b"x")  # what a killed run leaves: a checkpoint, no summary
    code, err = cli_inprocess("ris_thz.train", *TINY, f"out_dir={run_dir}", hydra_dir=tmp_path / "h")
    line = assert_one_line_error(code, err, "out_dir", "an unfinished run (checkpoint.pt, no summary.json)")
    assert f"resume={run_dir}" in line
    assert sorted(p.name for p in run_dir.iterdir()) == ["checkpoint.pt"]
    (run_dir / "config.yaml").write_text("seed: 0\n")  # resume= the run's config instead of its dir
    code, err = cli_inprocess("ris_thz.train", f"resume={run_dir / 'config.yaml'}", hydra_dir=tmp_path / "h2")
    assert_one_line_error(code, err, "resume", "config.yaml': not a torch checkpoint file (pass a training run dir")


def test_figures_and_evaluate_refuse_a_dir_holding_results(tmp_path):
    figures, evaluation = tmp_path / "figures", tmp_path / "evaluation"
    (figures / "fig_lr").mkdir(parents=True)
    (figures / "REPORT.md").write_text("# report\n")
    evaluation.mkdir()
    (evaluation / "results.csv").write_text("scheme\n")
    code, err = cli_inprocess("ris_thz.figures", "only=[fig_lr]", "scale=smoke", f"out_dir={figures}",
                              hydra_dir=tmp_path / "h1")
    line = assert_one_line_error(code, err, "out_dir", "already holds a run's files (fig_lr)")
    assert "resume=" not in line and "overwrite=true" in line
    # the day's figures dir collects figures: another figure may still go there
    assert held_run(figures, (*FIGURES_MARKERS, "fig_power"), run_markers=False) is None
    code, err = cli_inprocess("ris_thz.evaluate", "num_channels=2", "schemes=[zf_wf]", f"out_dir={evaluation}",
                              hydra_dir=tmp_path / "h2")
    assert_one_line_error(code, err, "out_dir", "already holds a run's files (results.csv)")
    assert sorted(p.name for p in figures.iterdir()) == ["REPORT.md", "fig_lr"]
    assert sorted(p.name for p in evaluation.iterdir()) == ["results.csv"]


def test_out_dir_under_proc_names_out_dir(tmp_path):
    code, err = cli_inprocess("ris_thz.train", *TINY, "out_dir=/proc/x/run", hydra_dir=tmp_path / "h")
    assert_one_line_error(code, err, "out_dir", "/proc/x")


# ---- 2. every way a job ends is recorded ------------------------------------------------------------------
def test_a_crash_writes_failed_json_and_one_line(tmp_path, monkeypatch):
    import ris_thz.train

    def crash(cfg, out_dir, **kw):
        Path(out_dir, "config.yaml").write_text("seed: 0\n")
        raise RuntimeError("boom\nsecond line")

    monkeypatch.setattr(ris_thz.train, "run", crash)
    out = tmp_path / "run"
    code, err = cli_inprocess("ris_thz.train", *TINY, f"out_dir={out}", hydra_dir=tmp_path / "h")
    assert code == 1 and "Traceback" not in err, err
    (line,) = error_lines(err)
    assert line == f"error: RuntimeError: boom second line (crashed; traceback in {out / FAILED_NAME})"
    record = json.loads((out / FAILED_NAME).read_text())
    assert record["status"] == "crashed" and record["exit_code"] == 1 and record["exception"] == "RuntimeError"
    assert "raise RuntimeError" in record["traceback"] and not (out / LOCK_NAME).exists()


class SegfaultOnSeed13(Callback):
    """A Hydra callback (``+hydra.callbacks.segv._target_=test_rundir_lifecycle.SegfaultOnSeed13``): the job
    with seed 13 dies of a real SIGSEGV inside its task function (a stand-in for a native-code crash); the job
    with seed 1 writes ``<job dir>/started`` and waits (to be interrupted)."""

    def on_job_start(self, config, **kwargs):
        app = sys.modules["__main__"]  # python -m ris_thz.train: the app module runs as __main__
        if int(config.seed) not in (13, 1) or not hasattr(app, "run"):
            return
        self.original = app.run

        def segfault(*args, **kw):
            import ctypes

            ctypes.string_at(0)  # SIGSEGV

        def wait(cfg, out_dir, **kw):
            Path(out_dir, "started").write_text("")
            time.sleep(300)

        app.run = segfault if int(config.seed) == 13 else wait

    def on_job_end(self, config, job_return, **kwargs):
        if hasattr(self, "original"):
            sys.modules["__main__"].run = self.original
            del self.original


STEPS = ["budget.episodes=6", "budget.episode_steps=10", "budget.checkpoint_interval=7"]  # 60 steps


def _last_step(run_dir: Path) -> int:
    try:
        lines = (run_dir / "metrics.csv").read_text().splitlines()
        return int(float(lines[-1].split(",")[0])) if len(lines) > 1 else 0
    except (OSError, ValueError, IndexError):
        return 0


def _metrics(run_dir: Path) -> list[dict]:
    timing = {"elapsed_s", "env_steps_per_s", "frames_per_s", "updates_per_s"}
    with open(run_dir / "metrics.csv") as f:
        return [{k: v for k, v in row.items() if k not in timing} for row in csv.DictReader(f)]


def _signal_at_step(proc: subprocess.Popen, run_dir: Path, signum: int, step: int) -> None:
    deadline = time.monotonic() + 120
    while _last_step(run_dir) < step and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    proc.send_signal(signum)


@pytest.mark.slow  # five training runs and a sweep side by side (60-100 s measured on 2 cores shared with others)
def test_signals_segfaults_and_full_disks_are_recorded(tmp_path):
    """Side by side: a run SIGTERMed mid-training (checkpoint, one line, 143) and resumed equals an uninterrupted
    run, which prints to an ASCII-only stdout; a multirun whose first job segfaults (recorded as crashed, the
    other job runs with its thread count capped to the cores, the summary is written). Meanwhile in this process:
    a run SIGINTed mid-training (130) and one whose checkpoint hits the file size limit (one line naming out_dir)."""
    full = [*TINY, *STEPS, "budget.eval_refine_steps=1"]
    plain = _popen("ris_thz.train", *full, f"out_dir={tmp_path / 'plain'}", f"hydra.run.dir={tmp_path / 'h0'}",
                   env=_env(PYTHONIOENCODING="ascii"))
    term = _popen("ris_thz.train", *full, f"out_dir={tmp_path / 'term'}", f"hydra.run.dir={tmp_path / 'h1'}")
    sweep = _popen("ris_thz.train", "-m", *TINY, "seed=13,0,1", "budget.num_threads=100000",
                   "+hydra.callbacks.segv._target_=test_rundir_lifecycle.SegfaultOnSeed13",
                   f"hydra.sweep.dir={tmp_path / 'sweep'}", "hydra.sweep.subdir=${hydra.job.num}",
                   env=_env(PYTHONPATH=os.pathsep.join([str(REPO / "tests" / "apps"), str(REPO / "tests")])))
    _signal_at_step(term, tmp_path / "term", signal.SIGTERM, 10)

    # in this process meanwhile: SIGINT (a thread sends it once training is under way) ...
    intr, done = tmp_path / "intr", threading.Event()

    def send_sigint():
        while not done.is_set() and _last_step(intr) < 10:
            time.sleep(0.02)
        if not done.is_set():
            os.kill(os.getpid(), signal.SIGINT)

    sender = threading.Thread(target=send_sigint, daemon=True)
    sender.start()
    try:
        code, err = cli_inprocess("ris_thz.train", *full, f"out_dir={intr}", hydra_dir=tmp_path / "h2")
    finally:
        done.set()
        sender.join()
    outs = {"intr": ("", err)}
    codes = {"intr": code}
    # ... and a file size limit below the checkpoint's (~70 kB; the config, metrics, run info and replay fit)
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (30_000, hard))
    try:
        codes["disk"], err = cli_inprocess("ris_thz.train", *TINY, f"out_dir={tmp_path / 'disk'}",
                                           hydra_dir=tmp_path / "h3")
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
    outs["disk"] = ("", err)
    deadline = time.monotonic() + 200  # the sweep's job 2 under way: Ctrl-C the sweep
    while not (tmp_path / "sweep" / "2" / "started").exists() and sweep.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    sweep.send_signal(signal.SIGINT)
    for name, proc in (("plain", plain), ("term", term), ("sweep", sweep)):
        outs[name] = proc.communicate(timeout=300)
        codes[name] = proc.returncode

    # SIGTERM / SIGINT: a checkpoint of the step reached, one line, 143 / 130, failed.json "interrupted"
    for name, signum, code in (("term", "SIGTERM", 143), ("intr", "SIGINT", 130)):
        err = outs[name][1]
        assert codes[name] == code, err[-2000:]
        assert "Traceback" not in err and "leaked semaphore" not in err, err[-2000:]
        lines = [line for line in err.splitlines() if line.startswith("interrupted:")]
        assert len(lines) == 1 and lines[0].startswith(f"interrupted: {signum} at step "), err[-2000:]
        run_dir = tmp_path / name
        step = torch.load(run_dir / "checkpoint.pt", weights_only=True)["counters"]["step"]
        assert f"at step {step} of 60" in lines[0] and f"resume={run_dir}" in lines[0]
        record = json.loads((run_dir / FAILED_NAME).read_text())
        assert record["status"] == "interrupted" and record["signal"] == signum and record["exit_code"] == code
        assert not (run_dir / "summary.json").exists() and not (run_dir / LOCK_NAME).exists()

    # the uninterrupted run finished on an ASCII-only stdout ("±" printed as "?"); the SIGTERMed one resumed
    # equals it
    assert codes["plain"] == 0, outs["plain"][1][-2000:]
    assert " ? " in outs["plain"][0] and "UnicodeEncodeError" not in outs["plain"][1]
    resumed = _popen("ris_thz.train", f"resume={tmp_path / 'term'}", f"hydra.run.dir={tmp_path / 'h4'}")
    _, err = resumed.communicate(timeout=300)
    assert resumed.returncode == 0, err[-2000:]
    assert _metrics(tmp_path / "term") == _metrics(tmp_path / "plain")
    assert not (tmp_path / "term" / FAILED_NAME).exists()

    # the multirun: job 0 segfaulted (recorded with its signal), job 1 ran with the threads capped, job 2 was
    # interrupted by Ctrl-C: the sweep stops with 130 and its summary of the three
    err = outs["sweep"][1]
    assert codes["sweep"] == 130, err[-3000:]
    assert "the job was killed by SIGSEGV (segmentation fault)" in err and "leaked semaphore" not in err
    assert "budget.num_threads: 100000 > the" in err + outs["sweep"][0]
    assert "sweep: interrupted after 3 jobs (1 crashed, 1 interrupted, 1 ok)" in err and "Traceback" not in err
    with open(tmp_path / "sweep" / "sweep_summary.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["status"] for r in rows] == ["crashed", "ok", "interrupted"], rows
    assert rows[2]["exit_code"] == "130"
    record = json.loads((tmp_path / "sweep" / "0" / FAILED_NAME).read_text())
    assert record["signal"] == "SIGSEGV" and record["exit_code"] == -signal.SIGSEGV

    # the full disk: one line naming out_dir, no torch traceback, no half-written checkpoint
    err = outs["disk"][1]
    line = assert_one_line_error(codes["disk"], err, "out_dir", "cannot write the checkpoint")
    assert "inline_container" not in err and str(tmp_path / "disk") in line
    assert not list((tmp_path / "disk").glob("*checkpoint.pt*"))


def test_a_hydra_usage_error_is_one_line(tmp_path, monkeypatch, capsys):
    import ris_thz.train
    from cli import _reset_hydra

    monkeypatch.setattr(sys, "argv", ["ris_thz.train", "-m", "seed=0,1", f"hydra.sweep.dir={tmp_path / 's'}",
                                      "--cfg", "hydra"])
    _reset_hydra()
    try:
        with pytest.raises(SystemExit) as exit_:
            ris_thz.train.main()
    finally:
        _reset_hydra()
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "Traceback" not in err
    assert error_lines(err) == ["error: command line: Only one of --run, --multirun, --cfg, --info and "
                                "--shell_completion can be specified"]
    assert not (tmp_path / "s").exists()
