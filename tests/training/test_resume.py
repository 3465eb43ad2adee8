"""Exact resume: a run SIGKILLed mid-run and resumed from its last checkpoint ends with the same metrics.csv
values (timing columns aside) and summary.json as an uninterrupted run with the same seed; same config + seed
twice gives identical metric columns (determinism)."""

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

TIMING_COLUMNS = {"elapsed_s", "env_steps_per_s", "frames_per_s", "updates_per_s"}  # wall-clock, never equal
BASE = ["agent=ddpg", "+experiment=iid_literature", "network=small", "budget=smoke", "budget.episodes=4",
        "budget.episode_steps=25", "budget.checkpoint_interval=7", "budget.init_random_frames=40",
        "budget.eval_refine_steps=3", "budget.eval_polish_iters=2", "logger.log_interval=1", "num_envs=4",
        "eval_schemes=[zf_wf]"]
AGENTS = {"ddpg": ["agent=ddpg"], "sumrate": ["agent=sumrate"]}  # td3 / OU: same loop (measured, see docs/usage.md)


def _cmd(out: Path, extra: list[str]) -> list[str]:
    return [sys.executable, "-m", "ris_thz.train", *BASE, *extra, f"out_dir={out}", f"hydra.run.dir={out}/.h"]


def _env() -> dict:
    return dict(os.environ, WANDB_MODE="disabled", PYTHONHASHSEED="0")


def _metrics(path: Path) -> list[dict]:
    with open(path / "metrics.csv") as f:
        return [{k: v for k, v in row.items() if k not in TIMING_COLUMNS} for row in csv.DictReader(f)]


def _results(path: Path) -> dict:
    """summary.json without wall-clock numbers (solve times, per-second rates, seconds)."""
    def strip(x):
        if isinstance(x, dict):
            return {k: strip(v) for k, v in x.items()
                    if not any(t in k for t in ("time", "_ms", "ms_", "per_s", "seconds", "peak_"))}
        return [strip(v) for v in x] if isinstance(x, list) else x
    return strip(json.loads((path / "summary.json").read_text()))


def _last_step(path: Path) -> int:
    try:
        lines = (path / "metrics.csv").read_text().splitlines()
    except OSError:
        return 0
    try:
        return int(float(lines[-1].split(",")[0])) if len(lines) > 1 else 0
    except ValueError:  # a row half-written at this instant
        return 0


def _run_killed_then_resumed(out: Path, extra: list[str], kill_after_step: int) -> int:
    """SIGKILL the run once metrics.csv shows ``kill_after_step``, then resume it; the checkpoint's step."""
    proc = subprocess.Popen(_cmd(out, extra), env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while _last_step(out) < kill_after_step and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not (out / "summary.json").exists(), "the run finished before it could be killed"
    from ris_thz.checkpoint import load_checkpoint

    step = int(load_checkpoint(out)["counters"]["step"])
    resumed = subprocess.run([sys.executable, "-m", "ris_thz.train", f"resume={out}", f"hydra.run.dir={out}/.h"],
                             env=_env(), capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    return step


@pytest.mark.slow
@pytest.mark.parametrize("agent", list(AGENTS))
def test_killed_and_resumed_run_equals_uninterrupted_run(tmp_path, agent):
    """ddpg (Gaussian noise) also runs twice uninterrupted: same config + seed -> identical metric columns.
    td3 shares DDPG's loop and OU's state rides in the carrier, so ddpg and sumrate cover the code paths."""
    extra = AGENTS[agent]
    straight = [tmp_path / "straight", tmp_path / "again"][: 2 if agent == "ddpg" else 1]
    procs = [subprocess.Popen(_cmd(out, extra), env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True) for out in straight]  # side by side with the killed run (2 cores)
    killed = tmp_path / "killed"
    step = _run_killed_then_resumed(killed, extra, kill_after_step=30)
    for proc in procs:
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, err[-3000:]
    assert 0 < step < 100 and step % 7 == 0  # resumed from a mid-episode checkpoint, past the random frames
    a, b = _metrics(straight[0]), _metrics(killed)
    assert [r["step"] for r in b] == [str(s) for s in range(1, 101)]  # no row lost, none repeated
    assert a == b
    assert _results(straight[0]) == _results(killed)
    for again in straight[1:]:  # determinism
        assert _metrics(again) == a and _results(again) == _results(straight[0])
    info = json.loads((killed / "run_info.json").read_text())
    assert "resume=" in " ".join(info["resumed"][0]["argv"]) and "resume=" not in " ".join(info["argv"])


def test_resume_warns_when_the_replay_buffer_was_not_saved(tmp_path):
    from ris_thz.training.run import load_replay_file

    with pytest.warns(UserWarning, match="replay buffer was larger than budget.checkpoint_replay_max_gib"):
        load_replay_file(tmp_path, {"replay_step": None, "replay_skipped": True})
    with pytest.warns(UserWarning, match="missing or not from step 7"):
        load_replay_file(tmp_path, {"replay_step": 7})  # replay.pt deleted: an empty buffer, said so


def test_replay_state_round_trip_keeps_order_cursor_and_sampling():
    import torch
    from tensordict import TensorDict

    from ris_thz.training.resume import load_replay, replay_state
    from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer

    def buffer():
        return TensorDictReplayBuffer(storage=LazyTensorStorage(10), batch_size=4)

    original = buffer()
    for i in range(3):  # 18 items into 10 slots: wrapped, cursor at 8
        original.extend(TensorDict({"a": torch.arange(6.0).unsqueeze(-1) + 10 * i}, batch_size=[6]))
    assert replay_state(original, max_gib=0) is None  # 0 = never saved
    copy = buffer()
    load_replay(copy, replay_state(original, max_gib=1.0))
    torch.manual_seed(0)
    a = original.sample()["a"]
    torch.manual_seed(0)
    assert torch.equal(a, copy.sample()["a"])
    for rb in (original, copy):
        rb.extend(TensorDict({"a": torch.full((3, 1), 99.0)}, batch_size=[3]))
    assert torch.equal(original[:]["a"], copy[:]["a"])  # the next writes land in the same slots
