"""Metric sinks of the training app: ``metrics.csv`` always, plus wandb or TensorBoard (``logger.backend``).

* csv: ``<run dir>/metrics.csv``, one row per logged step, flushed at once (readable while the run is going).
  On resume, rows past the checkpoint's step are dropped and new rows are appended.
* wandb: ``wandb.init(mode=logger.mode, dir=<runs>/wandb, reinit="finish_previous")`` and ``finish()`` at the end
  of the job. ``mode`` is passed as a wandb kwarg (offline by default: no account, no network; ``wandb sync``
  later). Unlike torchrl's ``WandbLogger(offline=True)`` this works for every job of a same-process multirun.
  The jobs of a multirun share a wandb group (``group``: the sweep dir), and :func:`wandb_sweep_summary` adds a
  run of that group holding the sweep's summary table.
* tensorboard: ``torch.utils.tensorboard.SummaryWriter(<run dir>/tensorboard)``; ``make dashboard`` serves runs/
  (``SWEEP=<sweep dir>``: one sweep). :meth:`MetricsLogger.log_hparams` makes the run one row of TensorBoard's
  HParams view (its parameters and final metrics), so the jobs of a sweep sit side by side there.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import Any

BACKENDS = ("csv", "wandb", "tensorboard")
WANDB_MODES = ("offline", "online", "disabled")
HPARAM_METRIC_PREFIX = "hparams/"  # the scalar tags of the HParams view's metric columns


class MetricsLogger:
    def __init__(self, run_dir: str | Path, fields: list[str], *, backend: str = "csv", project: str = "ris_thz",
                 mode: str = "offline", run_name: str | None = None, config: dict | None = None,
                 resume_step: int | None = None, group: str | None = None):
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
            self._wandb = self._start_wandb(project, mode, run_name, config, group)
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
    def _start_wandb(self, project: str, mode: str, run_name: str | None, config: dict | None,
                     group: str | None):
        import wandb

        wandb_dir = wandb_dirs(self.run_dir)
        return wandb.init(project=project, name=run_name, dir=str(wandb_dir), mode=mode, config=config,
                          group=group, job_type="train" if group else None, reinit="finish_previous")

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

    def log_hparams(self, params: dict[str, Any], metrics: dict[str, float]) -> None:
        """The run's parameters and final metrics: one row of TensorBoard's HParams view (the metrics also as
        scalars ``hparams/<name>``, which its columns read); wandb: the metrics in the run's summary (its
        config holds the parameters)."""
        if self._wandb is not None:
            self._wandb.summary.update(dict(metrics))
        if self._tb is None:
            return
        from torch.utils.tensorboard.summary import hparams

        values = {k: v if isinstance(v, (bool, int, float, str)) else str(v) for k, v in params.items()}
        tags = {f"{HPARAM_METRIC_PREFIX}{k}": float(v) for k, v in metrics.items()}
        writer = self._tb._get_file_writer()
        for proto in hparams(values, tags):  # experiment, session start, session end
            writer.add_summary(proto)
        for tag, v in tags.items():
            self._tb.add_scalar(tag, v, 0)
        self._tb.flush()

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


def runs_root(path: str | Path) -> Path:
    """The enclosing ``runs`` folder of ``path`` (else ``path`` itself)."""
    path = Path(path)
    for parent in [path, *path.parents]:
        if parent.name == "runs":
            return parent
    return path


def wandb_dirs(path: str | Path) -> Path:
    """wandb's dirs below the ``runs`` folder around ``path`` (unless the environment names them); the run dir."""
    root = runs_root(path)
    os.environ.setdefault("WANDB_DIR", str(root / "wandb"))
    os.environ.setdefault("WANDB_CACHE_DIR", str(root / ".cache" / "wandb"))
    os.environ.setdefault("WANDB_CONFIG_DIR", str(root / ".cache" / "wandb-config"))
    wandb_dir = Path(os.environ["WANDB_DIR"])
    wandb_dir.mkdir(parents=True, exist_ok=True)
    return wandb_dir


def wandb_sweep_summary(sweep_dir: str | Path, rows: list[dict[str, Any]], counts: dict[str, int], *,
                        project: str = "ris_thz", mode: str = "offline") -> None:
    """One wandb run in the sweep's group (the sweep dir, as its jobs') holding the sweep summary: a table
    ``sweep_summary`` (one row per job) and the job counts by status in its summary."""
    import wandb

    if mode not in WANDB_MODES:
        raise ValueError(f"logger.mode: expected one of {list(WANDB_MODES)}, got {mode!r}")
    columns = list(dict.fromkeys(k for r in rows for k in r))
    data = [[r.get(c, "") for c in columns] for r in rows]
    run = wandb.init(project=project, name=f"{Path(sweep_dir).name}_summary", dir=str(wandb_dirs(sweep_dir)),
                     mode=mode, group=str(sweep_dir), job_type="sweep_summary", reinit="finish_previous")
    try:
        run.log({"sweep_summary": wandb.Table(columns=columns, data=data, allow_mixed_types=True)})
        run.summary.update({f"jobs_{status}": n for status, n in counts.items()})
    finally:
        run.finish()
