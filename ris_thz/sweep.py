"""Hydra multirun bookkeeping: a failed job is recorded in its dir and the sweep goes on; one summary per sweep.

Under ``-m`` (any launcher: basic, joblib ``hydra/launcher=parallel``, submitit ``local`` / ``slurm``) every job
runs in a child process forked by :func:`ris_thz.rundir.clean_errors` (``RIS_THZ_FORK_JOBS=0``: in the launcher's
process). A job that is rejected (bad input, exit code 2), diverges (exit code 3) or raises (a crash) writes
``failed.json`` into its own dir (:func:`ris_thz.rundir.record_failed_job`); a job that dies of a signal (a
segfault, the OOM killer's SIGKILL) is recorded by its parent as ``crashed`` with the signal; either way the
launcher runs the other jobs. At the end :class:`SweepSummary` (a Hydra callback, ``hydra.callbacks`` in
``conf/train.yaml`` / ``conf/evaluate.yaml``) reads every job dir and writes ``sweep_summary.csv`` and
``sweep_summary.json`` into the sweep dir: one row per job with its overrides, status
(``ok`` / ``rejected`` / ``diverged`` / ``crashed`` / ``interrupted`` / ``missing``), error and key metrics. The
sweep's exit code is 0 when every job is ``ok``, else :data:`EXIT_SWEEP_FAILED`. SIGINT (Ctrl-C) / SIGTERM stop
the sweep (basic launcher): the running job checkpoints (``interrupted``), the summary of the jobs so far is
written and the sweep exits 130 / 143.
"""

from __future__ import annotations

import csv
import io
import json
import sys
from pathlib import Path
from typing import Any

from .evaluation.summary import key_metrics
from .hpo import REQUEUED, trial_columns
from .logger import wandb_sweep_summary
from .rundir import EXIT_SWEEP_FAILED, FAILED_NAME, LAST_SWEEP, job_number, write_json_atomic, write_text_atomic

__all__ = ["EXIT_SWEEP_FAILED", "SweepSummary", "job_row", "key_metrics", "write_sweep_summary"]

SUMMARY_NAME = "sweep_summary"


# ---- the summary -----------------------------------------------------------------------------------------
def _overrides(job_dir: Path) -> list[str]:
    try:
        from omegaconf import OmegaConf

        return [str(o) for o in OmegaConf.load(job_dir / ".hydra" / "overrides.yaml")]
    except Exception:  # noqa: BLE001  (no or unreadable overrides file)
        return []


def job_row(job_dir: Path) -> dict[str, Any]:
    """One job: its dir, overrides, status, exit code, error and :func:`key_metrics`."""
    row: dict[str, Any] = {"job": job_dir.name, "overrides": " ".join(_overrides(job_dir)), "status": "missing",
                           "exit_code": "", "error": ""}
    failed = job_dir / FAILED_NAME
    if failed.is_file():
        try:
            record = json.loads(failed.read_text())
        except (OSError, ValueError):
            record = {}
        row.update(status=record.get("status", "crashed"), exit_code=record.get("exit_code", ""),
                   error=record.get("error", record.get("message", "")))
        return row
    summary = job_dir / "summary.json"
    if summary.is_file():
        try:
            row.update(status="ok", exit_code=0, **key_metrics(json.loads(summary.read_text())))
        except (OSError, ValueError):
            row.update(status="crashed", error="summary.json unreadable")
    return row


def job_dirs(sweep_dir: Path) -> list[Path]:
    """The sweep's job dirs (those with Hydra's ``.hydra/``), in job-number order."""
    dirs = [p.parent for p in Path(sweep_dir).glob("*/.hydra") if p.is_dir()]  # a job killed early has no overrides.yaml
    return sorted(dirs, key=lambda p: (job_number(p), p.name))


def write_sweep_summary(sweep_dir: str | Path) -> dict[str, Any]:
    """Write ``sweep_summary.csv`` / ``.json`` into ``sweep_dir``; returns {rows, counts, path}. An Optuna search
    (:mod:`ris_thz.hpo`) adds each job's trial number, state, value and parameters (``param:<key>``)."""
    sweep_dir = Path(sweep_dir)
    dirs = job_dirs(sweep_dir)
    rows = [job_row(d) for d in dirs]
    trials = trial_columns(sweep_dir)
    for d, row in zip(dirs, rows):
        row.update(trials.get(job_number(d), {}))
    fixed = ["job", "overrides", "status", "exit_code", "error"]
    trial = [k for k in ("trial", "trial_state", "value") if any(k in r for r in rows)]
    trial += sorted({k for r in rows for k in r if k.startswith("param:")})
    metrics = sorted({k for r in rows for k in r} - set(fixed) - set(trial))
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=fixed + trial + metrics, restval="")
    writer.writeheader()
    writer.writerows(rows)
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    write_text_atomic(sweep_dir / f"{SUMMARY_NAME}.csv", buf.getvalue())
    write_json_atomic(sweep_dir / f"{SUMMARY_NAME}.json", {"sweep_dir": str(sweep_dir), "counts": counts,
                                                           "jobs": rows})
    return {"rows": rows, "counts": counts, "path": sweep_dir / f"{SUMMARY_NAME}.csv"}


from . import rundir as _rundir

_rundir.SWEEP_SUMMARY_WRITER = write_sweep_summary  # an interrupted multirun writes its summary (rundir._stop_sweep)

try:
    from hydra.experimental.callback import Callback
except ImportError:  # pragma: no cover  (hydra is a dependency; keeps the module importable without it)
    Callback = object


class SweepSummary(Callback):
    """Hydra callback: after a multirun, the sweep summary (:func:`write_sweep_summary`) and one line."""

    def on_multirun_end(self, config, **kwargs) -> None:
        sweep_dir = Path(str(config.hydra.sweep.dir))
        try:
            result = write_sweep_summary(sweep_dir)
        except OSError as err:
            print(f"warning: sweep summary not written: {err}", file=sys.stderr)
            return
        from omegaconf import OmegaConf

        if OmegaConf.select(config, "logger.backend") == "wandb":  # the table beside the jobs, in their group
            try:
                wandb_sweep_summary(sweep_dir, result["rows"], result["counts"],
                                    project=str(OmegaConf.select(config, "logger.project", default="ris_thz")),
                                    mode=str(OmegaConf.select(config, "logger.mode", default="offline")))
            except Exception as err:  # noqa: BLE001  (the csv / json summary stands; wandb is a view of it)
                print(f"warning: sweep summary not logged to wandb: {err}", file=sys.stderr)
        failed = sum(n for status, n in result["counts"].items() if status not in ("ok", REQUEUED))
        LAST_SWEEP.update(failed=failed, path=str(result["path"]))  # the CLI turns it into the exit code
        counts = ", ".join(f"{n} {status}" for status, n in sorted(result["counts"].items()))
        print(f"sweep: {len(result['rows'])} jobs ({counts}) -> {result['path']}",
              file=sys.stderr if failed else sys.stdout)
