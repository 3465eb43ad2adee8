"""Metric sinks of the training app: ``metrics.csv`` always, plus wandb or TensorBoard (``logger.backend``).

* csv: ``<run dir>/metrics.csv``, one row per logged step, flushed at once (readable while the run is going).
  On resume, rows past the checkpoint's step are dropped and new rows are appended.
* wandb: ``wandb.init(mode=logger.mode, dir=<runs>/wandb, reinit="finish_previous")`` and ``finish()`` at the end
  of the job. ``mode`` is passed as a wandb kwarg (offline by default: no account, no network; ``wandb sync``
  later). Unlike torchrl's ``WandbLogger(offline=True)`` this works for every job of a same-process multirun.
* tensorboard: ``torch.utils.tensorboard.SummaryWriter(<run dir>/tensorboard)``; ``make dashboard`` serves runs/.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import Any

BACKENDS = ("csv", "wandb", "tensorboard")
WANDB_MODES = ("offline", "online", "disabled")


class MetricsLogger:
    def __init__(self, run_dir: str | Path, fields: list[str], *, backend: str = "csv", project: str = "ris_thz",
                 mode: str = "offline", run_name: str | None = None, config: dict | None = None,
                 resume_step: int | None = None):
        if backend not in BACKENDS:
            raise ValueError(f"logger.backend: expected one of {list(BACKENDS)}, got {backend!r}")
        if backend == "wandb" and mode not in WANDB_MODES:
            raise ValueError(f"logger.mode: expected one of {list(WANDB_MODES)}, got {mode!r}")
        self.run_dir = Path(run_dir)
        self.fields = list(fields)
        self.backend = backend
        self.path = self.run_dir / "metrics.csv"
        self._open_csv(resume_step)
        self._wandb = None
        self._tb = None
        if backend == "wandb":
            self._wandb = self._start_wandb(project, mode, run_name, config)
        elif backend == "tensorboard":
            from torch.utils.tensorboard import SummaryWriter

            self._tb = SummaryWriter(log_dir=str(self.run_dir / "tensorboard"))

    # ---- csv -------------------------------------------------------------------------------------------
    def _open_csv(self, resume_step: int | None) -> None:
        kept: list[dict] = []
        if resume_step is not None and self.path.exists():
            with self.path.open(newline="") as f:
                kept = [row for row in csv.DictReader(f) if row.get("step") and int(float(row["step"])) <= resume_step]
        self._file = self.path.open("w", newline="")
        self._csv = csv.DictWriter(self._file, fieldnames=self.fields, extrasaction="ignore")
        self._csv.writeheader()
        for row in kept:
            self._csv.writerow(row)
        self._file.flush()

    # ---- wandb -----------------------------------------------------------------------------------------
    def _start_wandb(self, project: str, mode: str, run_name: str | None, config: dict | None):
        import wandb

        runs_root = self._runs_root()
        os.environ.setdefault("WANDB_DIR", str(runs_root / "wandb"))
        os.environ.setdefault("WANDB_CACHE_DIR", str(runs_root / ".cache" / "wandb"))
        os.environ.setdefault("WANDB_CONFIG_DIR", str(runs_root / ".cache" / "wandb-config"))
        wandb_dir = Path(os.environ["WANDB_DIR"])
        wandb_dir.mkdir(parents=True, exist_ok=True)
        return wandb.init(project=project, name=run_name, dir=str(wandb_dir), mode=mode, config=config,
                          reinit="finish_previous")

    def _runs_root(self) -> Path:
        """The enclosing ``runs`` folder of the run dir (else the run dir itself)."""
        for parent in [self.run_dir, *self.run_dir.parents]:
            if parent.name == "runs":
                return parent
        return self.run_dir

    # ---- api ---------------------------------------------------------------------------------------------
    def log(self, row: dict[str, Any]) -> None:
        row = {k: (float(v) if hasattr(v, "item") else v) for k, v in row.items()}
        self._csv.writerow(row)
        self._file.flush()
        step = int(row.get("step", 0))
        scalars = {k: v for k, v in row.items() if isinstance(v, (int, float)) and k != "step"}
        if self._wandb is not None:
            self._wandb.log(scalars, step=step)
        if self._tb is not None:
            for k, v in scalars.items():
                self._tb.add_scalar(f"train/{k}", v, step)

    def log_summary(self, values: dict[str, float]) -> None:
        if self._wandb is not None:
            for k, v in values.items():
                self._wandb.summary[k] = v
        if self._tb is not None:
            for k, v in values.items():
                self._tb.add_scalar(f"eval/{k}", v, 0)

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()
        if self._wandb is not None:
            self._wandb.finish()
            self._wandb = None
        if self._tb is not None:
            self._tb.close()
            self._tb = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
