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
import math
import sys
from pathlib import Path
from typing import Any

from .rundir import EXIT_SWEEP_FAILED, FAILED_NAME, LAST_SWEEP, write_json_atomic, write_text_atomic

__all__ = ["EXIT_SWEEP_FAILED", "SweepSummary", "job_row", "key_metrics", "write_sweep_summary"]

SUMMARY_NAME = "sweep_summary"


# ---- the summary -----------------------------------------------------------------------------------------
def _overrides(job_dir: Path) -> list[str]:
    try:
        from omegaconf import OmegaConf

        return [str(o) for o in OmegaConf.load(job_dir / ".hydra" / "overrides.yaml")]
    except Exception:  # noqa: BLE001  (no or unreadable overrides file)
        return []


def _finite(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def key_metrics(summary: dict) -> dict[str, float]:
    """The numbers a sweep table shows from a job's ``summary.json``: a training run's single action, result
    and ratios (to the best classical scheme, AO, random search, theta = 1); an evaluation's mean sum rate per
    scheme at its first distance."""
    out: dict[str, float] = {}
    label = summary.get("label")
    schemes = summary.get("schemes") or {}
    if label and label in schemes:  # a training run
        out["mean_sum_rate"] = schemes[label].get("mean_sum_rate")
        single = summary.get("policy_single_action") or {}
        out["single_action_sum_rate"] = single.get("mean_sum_rate")
        for scheme, ratio in (single.get("ratio_to") or {}).items():
            out[f"single_action_ratio_to_{scheme}"] = ratio
        out["ratio_to_best_classical"] = summary.get("ratio_to_best_classical")
        out["ratio_to_random_search"] = summary.get("ratio_to_random_search")
        out["ratio_to_theta_one"] = (summary.get("theta_one") or {}).get("ratio")
        out["train_seconds"] = (summary.get("train") or {}).get("seconds_this_session")
    else:  # an evaluation: rows of {distance_m, scheme, mean_sum_rate, ...}; the first distance's
        rows = summary.get("summary") or []
        first = rows[0].get("distance_m") if rows and isinstance(rows[0], dict) else None
        for row in rows:
            if isinstance(row, dict) and row.get("distance_m") == first:
                out[f"{row.get('scheme')}_mean_sum_rate"] = row.get("mean_sum_rate")
    return {k: float(v) for k, v in out.items() if _finite(v)}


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
    dirs = [p.parent.parent for p in Path(sweep_dir).glob("*/.hydra/overrides.yaml")]

    def number(p: Path):
        head = p.name.split("_", 1)[0]
        return (int(head), p.name) if head.isdigit() else (sys.maxsize, p.name)

    return sorted(dirs, key=number)


def write_sweep_summary(sweep_dir: str | Path) -> dict[str, Any]:
    """Write ``sweep_summary.csv`` / ``.json`` into ``sweep_dir``; returns {rows, counts, path}."""
    sweep_dir = Path(sweep_dir)
    rows = [job_row(d) for d in job_dirs(sweep_dir)]
    fixed = ["job", "overrides", "status", "exit_code", "error"]
    metrics = sorted({k for r in rows for k in r} - set(fixed))
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=fixed + metrics, restval="")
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
        failed = sum(n for status, n in result["counts"].items() if status != "ok")
        LAST_SWEEP.update(failed=failed, path=str(result["path"]))  # the CLI turns it into the exit code
        counts = ", ".join(f"{n} {status}" for status, n in sorted(result["counts"].items()))
        print(f"sweep: {len(result['rows'])} jobs ({counts}) -> {result['path']}",
              file=sys.stderr if failed else sys.stdout)
