"""`make dashboard`: TensorBoard serves a training run's scalars (local server, bounded time, killed after)."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from hydra_cache import tiny_train_cfg as _cfg

from ris_thz.train import run


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _tensorboard() -> list[str] | None:
    exe = Path(sys.executable).with_name("tensorboard")
    if exe.exists():
        return [str(exe)]
    return [shutil.which("tensorboard")] if shutil.which("tensorboard") else None


def test_tensorboard_lists_the_runs_scalars(tmp_path):
    pytest.importorskip("tensorboard")
    cmd = _tensorboard()
    if cmd is None:
        pytest.skip("tensorboard executable not found")
    logdir = tmp_path / "runs"
    run(_cfg("logger=tensorboard", "budget.episodes=1", "budget.episode_steps=10", "budget.eval_refine_steps=2"),
        logdir / "run1", progress=False)
    assert list((logdir / "run1" / "tensorboard").glob("events.out.tfevents.*"))

    port = _free_port()
    proc = subprocess.Popen([*cmd, "--logdir", str(logdir), "--host", "127.0.0.1", "--port", str(port),
                             "--reload_interval", "1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env={**os.environ, "TF_CPP_MIN_LOG_LEVEL": "3"})
    try:
        base = f"http://127.0.0.1:{port}"
        deadline, tags, page = time.time() + 90, {}, ""
        while time.time() < deadline:
            if proc.poll() is not None:
                pytest.fail(f"tensorboard exited with code {proc.returncode}")
            try:
                page = urllib.request.urlopen(base + "/", timeout=5).read().decode(errors="replace")
                tags = json.loads(urllib.request.urlopen(base + "/data/plugin/scalars/tags", timeout=5).read())
                if any("train/reward" in t for t in tags.values()):
                    break
            except OSError:
                pass
            time.sleep(1)
        assert "tensorboard" in page.lower()
        run_name = next(name for name in tags if name.startswith("run1"))
        assert {"train/reward", "train/average_reward", "train/loss_value"} <= set(tags[run_name])
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)
