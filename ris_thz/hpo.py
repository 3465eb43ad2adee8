"""Hyper-parameter search with Optuna through Hydra's sweeper (``hydra-optuna-sweeper``, the ``hpo`` extra).

    python -m ris_thz.train -m +hpo=learner hydra.sweeper.n_trials=8 budget=smoke
    python -m ris_thz.train -m +hpo=learner hydra.sweeper.n_trials=8 budget=smoke hydra.sweep.dir=<its dir>  # resume

A preset ``conf/hpo/<name>.yaml`` selects the sweeper (``hydra/sweeper=optuna``), a TPE sampler seeded by
``seed``, the search space (``hydra.sweeper.params``) and the study, stored in ``<sweep dir>/optuna.db``
(SQLite). Every trial is one training job; the value it returns is its ``objective`` (maximised,
:func:`ris_thz.evaluation.summary.objective_value`); a failed job returns none and is a failed trial, and the
search goes on (``max_failure_rate: 1.0``).

:class:`OptunaStudy`, a Hydra callback the presets add, makes the search resumable and reports it:

* before the sweep (``on_multirun_start``): the sweep dir and its study exist; a trial a killed search left
  running is marked failed and its parameters are queued again (it runs first); ``hydra.sweeper.n_trials`` is the
  search's total, so only the trials still missing run (n_trials - finished, failed ones included); the killed
  job's row in the sweep summary says ``requeued`` (not counted as a failed job); job numbers
  continue from the study's trial count, so job ``n`` is trial ``n``; the sampler's seed becomes
  ``seed + trials so far`` (a resumed search does not replay the first session's random draws).
  ``<sweep dir>/hpo.json`` records the study (storage, name, objective, n_trials) for the summary and the report.
* after the sweep (``on_multirun_end``): ``hpo_report.md`` (best trial, parameter importances, every trial) and
  ``hpo_trials.png`` (value vs trial, the running best) in the sweep dir. ``sweep_summary.csv`` gets each job's
  trial number, state, value and parameters (:func:`trial_columns`, read by :mod:`ris_thz.sweep`).

One search per study at a time: a trial found running when a search starts is taken for a killed one.
"""

from __future__ import annotations

import json
import math
import sys
import warnings
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf, open_dict, read_write

from .rundir import FAILED_NAME, atomic_path, job_number, write_json_atomic, write_text_atomic

__all__ = ["OptunaStudy", "prepare_study", "trial_columns", "write_report", "STUDY_RECORD", "REPORT_NAME"]

STUDY_RECORD = "hpo.json"
REPORT_NAME = "hpo_report.md"
PLOT_NAME = "hpo_trials.png"
REQUEUED = "requeued"  # the status of a job killed with its search whose parameters ran again (not a failure)
JOB_NUMBER_RESOLVER = "hpo_job_number"  # ris_thz.config registers it: hydra.job.num + the search's first trial


def _is_optuna(config: DictConfig) -> bool:
    target = str(OmegaConf.select(config, "hydra.sweeper._target_", default="") or "")
    return target.endswith("OptunaSweeper")


def _sqlite_path(storage: str) -> Path | None:
    prefix = "sqlite:///"
    return Path(storage[len(prefix):]) if storage.startswith(prefix) else None


def load_study(storage: str, study_name: str, direction: str = "maximize"):
    """The study in ``storage`` (created when absent)."""
    import logging

    import optuna

    logging.getLogger("alembic").setLevel(logging.WARNING)  # its INFO lines on every storage open
    path = _sqlite_path(storage)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)  # sqlite makes the file, not its dir
    return optuna.create_study(study_name=study_name, storage=storage, direction=direction, load_if_exists=True)


def _direction(config: DictConfig) -> str:
    direction = OmegaConf.select(config, "hydra.sweeper.direction", default="maximize")
    return str(getattr(direction, "name", direction))


def prepare_study(config: DictConfig) -> dict[str, Any]:
    """Make ``config`` (the multirun's, before the sweeper is built from it) continue the search stored in its
    study (module doc): stale running trials failed and queued again, ``n_trials`` cut to the missing ones, job
    numbers and the sampler seed moved on. Returns the record written to ``<sweep dir>/hpo.json``."""
    import optuna
    from optuna.trial import TrialState

    sweeper = config.hydra.sweeper
    sweep_dir = Path(str(config.hydra.sweep.dir))
    sweep_dir.mkdir(parents=True, exist_ok=True)
    storage, name = sweeper.get("storage"), sweeper.get("study_name")
    if not storage or not name:
        raise ValueError("hydra.sweeper.storage / study_name: a resumable search needs both (the hpo presets set "
                         "storage: sqlite:///${hydra.sweep.dir}/optuna.db)")
    study = load_study(str(storage), str(name), _direction(config))
    trials = study.get_trials(deepcopy=False)
    stale = [t for t in trials if t.state == TrialState.RUNNING]
    finished = sum(t.state in (TrialState.COMPLETE, TrialState.PRUNED, TrialState.FAIL) for t in trials)
    for t in stale:  # a killed search's trial: failed, and its parameters run again first
        study.tell(t.number, state=TrialState.FAIL)
        with warnings.catch_warnings():  # optuna 2.10 marks enqueue_trial experimental
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            study.enqueue_trial(dict(t.params))
    after = study.get_trials(deepcopy=False)
    waiting = [t.number for t in after if t.state == TrialState.WAITING]
    for t, again in zip(stale, waiting[len(waiting) - len(stale):]):  # the killed jobs' rows say where they went
        _mark_requeued(sweep_dir, t.number, again)
    first = min(waiting) if waiting else len(after)  # the number the sweeper's first ask() gets
    total = int(sweeper.n_trials)
    with read_write(config.hydra), open_dict(config.hydra):
        sweeper.n_trials = max(0, total - finished)
        seed = OmegaConf.select(config, "hydra.sweeper.sampler.seed")
        if first and seed is not None:
            sweeper.sampler.seed = int(seed) + first
        if first:  # job n = trial n: the jobs are composed from hydra.overrides.hydra plus the trial's overrides
            subdir = str(OmegaConf.to_container(config.hydra.sweep, resolve=False)["subdir"])
            if "${hydra.job.num}" in subdir:
                numbered = subdir.replace("${hydra.job.num}", f"${{{JOB_NUMBER_RESOLVER}:{first}}}")
                config.hydra.overrides.hydra.append(f"hydra.sweep.subdir='{numbered}'")
    record = {"storage": str(storage), "study_name": str(name), "direction": _direction(config),
              "objective": str(config.get("objective", "ratio")), "n_trials": total, "finished_before": finished,
              "first_trial_this_session": first, "requeued": [t.number for t in stale],
              "sampler": str(OmegaConf.select(config, "hydra.sweeper.sampler._target_", default="")).rsplit(".", 1)[-1],
              "sampler_seed": OmegaConf.select(config, "hydra.sweeper.sampler.seed")}
    write_json_atomic(sweep_dir / STUDY_RECORD, record)
    return record


def _mark_requeued(sweep_dir: Path, number: int, again: int) -> None:
    """``failed.json`` (status :data:`REQUEUED`) in the dir of job ``number``, killed with its search."""
    for d in sweep_dir.iterdir():
        if d.is_dir() and job_number(d) == number and not (d / "summary.json").exists():
            write_json_atomic(d / FAILED_NAME, {"status": REQUEUED, "exit_code": "", "error": f"killed with its "
                                                f"search; its parameters ran again as trial {again}"})


def _record(sweep_dir: Path) -> dict | None:
    try:
        return json.loads((Path(sweep_dir) / STUDY_RECORD).read_text())
    except (OSError, ValueError):
        return None


def _trials(sweep_dir: Path):
    """(record, study, trials) of the search whose study ``sweep_dir`` records, or None (no search, no optuna)."""
    record = _record(sweep_dir)
    if record is None:
        return None
    try:
        study = load_study(record["storage"], record["study_name"], record.get("direction", "maximize"))
    except Exception as err:  # noqa: BLE001  (optuna missing, storage gone: the summary goes on without it)
        print(f"warning: study of {sweep_dir} not read: {err}", file=sys.stderr)
        return None
    return record, study, study.get_trials(deepcopy=False)


def trial_columns(sweep_dir: str | Path) -> dict[int, dict[str, Any]]:
    """{job number: {trial, trial_state, value, param:<name>...}} of the search recorded in ``sweep_dir`` (job n
    is trial n, :func:`prepare_study`); {} when the sweep was no Optuna search."""
    found = _trials(Path(sweep_dir))
    if found is None:
        return {}
    _, _, trials = found
    out = {}
    for t in trials:
        row = {"trial": t.number, "trial_state": t.state.name,
               "value": t.value if t.value is not None and math.isfinite(t.value) else ""}
        row.update({f"param:{k}": v for k, v in t.params.items()})
        out[t.number] = row
    return out


def _importances(study) -> tuple[dict[str, float], str]:
    """Optuna's parameter importances of the complete trials (mean decrease in impurity of a seeded random
    forest; optuna 2.10's fANOVA fails on current scikit-learn trees), or ({}, why not)."""
    import optuna

    how = "mean decrease in impurity of a random forest, optuna.importance"
    try:
        evaluator = optuna.importance.MeanDecreaseImpurityImportanceEvaluator(seed=0)
        return dict(optuna.importance.get_param_importances(study, evaluator=evaluator)), how
    except Exception as err:  # noqa: BLE001  (too few complete trials, a single value, a missing dependency)
        return {}, f"not computed: {type(err).__name__}: {' '.join(str(err).split())}"


def _plot(trials, path: Path, objective: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    done = [(t.number, t.value) for t in trials if t.state.name == "COMPLETE" and t.value is not None]
    failed = [t.number for t in trials if t.state.name == "FAIL"]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    if done:
        numbers, values = zip(*done)
        ax.plot(numbers, values, "o", label="trial")
        best, running = -math.inf, []
        for v in values:
            best = max(best, v)
            running.append(best)
        ax.step(numbers, running, where="post", label="best so far")
        if failed:
            ax.plot(failed, [min(values)] * len(failed), "x", color="tab:red", label="failed")
    ax.set_xlabel("trial")
    ax.set_ylabel(f"objective ({objective})")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)


def _fmt(v: Any) -> str:
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def write_report(sweep_dir: str | Path, jobs: dict[int, str] | None = None) -> Path | None:
    """``hpo_report.md`` and ``hpo_trials.png`` of the search recorded in ``sweep_dir``; ``jobs``: {job number:
    job dir name} (to name the best trial's dir). The report's path, or None when there is no search."""
    sweep_dir = Path(sweep_dir)
    found = _trials(sweep_dir)
    if found is None:
        return None
    record, study, trials = found
    objective = record.get("objective", "ratio")
    states: dict[str, int] = {}
    for t in trials:
        states[t.state.name] = states.get(t.state.name, 0) + 1
    lines = [f"# Optuna search `{record['study_name']}`", "",
             f"Sweep dir `{sweep_dir}`, study `{record['storage']}`; sampler {record.get('sampler') or '?'} "
             f"(seed {record.get('sampler_seed')}), direction {record.get('direction')}, objective `{objective}`. "
             f"{len(trials)} trials of n_trials = {record['n_trials']}: "
             + ", ".join(f"{n} {s.lower()}" for s, n in sorted(states.items())) + ".", ""]
    complete = [t for t in trials if t.state.name == "COMPLETE" and t.value is not None]
    lines.append("## Best trial")
    if complete:
        best = max(complete, key=lambda t: t.value) if record.get("direction") != "minimize" else \
            min(complete, key=lambda t: t.value)
        where = f" (job dir `{jobs[best.number]}`)" if jobs and best.number in jobs else ""
        lines += [f"Trial {best.number}{where}: **{objective} = {best.value:.6g}**", "",
                  "| parameter | value |", "|---|---|"]
        lines += [f"| `{k}` | {_fmt(v)} |" for k, v in best.params.items()]
    else:
        lines.append("No trial completed.")
    importances, how = _importances(study) if len(complete) >= 2 else ({}, "not computed: fewer than 2 complete trials")
    lines += ["", f"## Parameter importances ({how})"]
    if importances:
        lines += ["| parameter | importance |", "|---|---|"]
        lines += [f"| `{k}` | {v:.3f} |" for k, v in importances.items()]
    _plot(trials, sweep_dir / PLOT_NAME, objective)
    lines += ["", "## Value vs trial", f"![{objective} vs trial]({PLOT_NAME})", "", "## Trials"]
    names = sorted({k for t in trials for k in t.params})
    lines += ["| trial | state | value | " + " | ".join(f"`{n}`" for n in names) + " |",
              "|---" * (3 + len(names)) + "|"]
    for t in trials:
        value = _fmt(t.value) if t.value is not None else ""
        lines.append(f"| {t.number} | {t.state.name.lower()} | {value} | "
                     + " | ".join(_fmt(t.params.get(n, "")) for n in names) + " |")
    path = sweep_dir / REPORT_NAME
    write_text_atomic(path, "\n".join(lines) + "\n")
    return path


try:
    from hydra.experimental.callback import Callback
except ImportError:  # pragma: no cover  (hydra is a dependency)
    Callback = object


class OptunaStudy(Callback):
    """Hydra callback of the hpo presets: :func:`prepare_study` before an Optuna multirun, :func:`write_report`
    after it (module doc). Under another sweeper it does nothing."""

    def on_multirun_start(self, config: DictConfig, **kwargs) -> None:
        if not _is_optuna(config):
            return
        record = prepare_study(config)
        if record["finished_before"] or record["requeued"]:
            print(f"hpo: study {record['study_name']} continues: {record['finished_before']} of "
                  f"{record['n_trials']} trials finished, {len(record['requeued'])} interrupted queued again, "
                  f"{config.hydra.sweeper.n_trials} to run", file=sys.stderr)

    def on_multirun_end(self, config: DictConfig, **kwargs) -> None:
        if not _is_optuna(config):
            return
        sweep_dir = Path(str(config.hydra.sweep.dir))
        jobs = {job_number(d): d.name for d in sweep_dir.iterdir() if d.is_dir() and job_number(d) != sys.maxsize}
        try:
            path = write_report(sweep_dir, jobs)
        except OSError as err:
            print(f"warning: hpo report not written: {err}", file=sys.stderr)
            return
        if path is not None:
            print(f"hpo: report -> {path}")
