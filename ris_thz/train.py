"""Training app: ``python -m ris_thz.train`` -- one training run of any registered agent (Hydra entry point).

    python -m ris_thz.train hop=2 users=32                      # the defaults of conf/train.yaml
    python -m ris_thz.train agent=ddpg_paper budget=smoke       # the paper's recipe (Table I)
    python -m ris_thz.train mode=online                         # optimise a fixed (evaluation) channel set
    python -m ris_thz.train resume=runs/2025-01-01/12-00-00_x   # continue a killed run
    python -m ris_thz.train -m hop=1,2 users=4,32 budget=smoke  # multirun (hydra/launcher=parallel for joblib)

The app returns the run's ``objective`` (``ratio``, the default: the held-out single action over the best
classical scheme of the run; ``rate``: its mean sum rate; ``policy_plus_ao``: that action refined by AO over the
best classical scheme), so any Hydra sweeper can optimise it (``-m hydra/sweeper=...``).

Every run writes into its Hydra run dir ``runs/<date>/<time>_<overrides>/``: ``config.yaml`` and
``run_info.json``, ``metrics.csv`` (one row every ``logger.log_interval`` env steps), ``checkpoint.pt``
(atomic, every ``budget.checkpoint_interval`` env steps and at the end) and ``summary.json`` (evaluation).
The work is :func:`ris_thz.training.run` (modes, labels, resume: see there).

Errors: a bad input (override, config value, ``resume`` path or checkpoint, file system) is one line
``error: <key>: ...`` on stderr and exit code 2, checked before anything is written (a rejected run leaves no
run dir); a run that diverges (non-finite loss, reward or gradient) stops with one line naming the step and the
quantity, exit code 3, keeps its last good ``checkpoint.pt`` and writes ``failed.json``. ``HYDRA_FULL_ERROR=1``
shows Hydra's full trace.

A run dir belongs to one run (:func:`ris_thz.rundir.claim_run_dir`): ``out_dir`` holding another run (finished,
failed or killed) is refused with one line (exit code 2; ``resume=`` continues it, ``overwrite=true`` replaces
it), and ``<run dir>/.lock`` (held for the run's life; a dead PID's lock is stale) refuses a second run started
into a running run's dir. A crash (any other exception) writes ``failed.json`` (status ``crashed``, exception,
traceback), one line, exit code 1. SIGTERM / SIGINT stop the run at the end of its step with a checkpoint and
one line ``interrupted: ...``, exit code 143 / 130 (``resume=`` continues exactly). ``budget.num_threads`` above
the cores this process may use is capped to them with a warning.
"""

from __future__ import annotations

import logging
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from .checkpoint import load_checkpoint
from .config import CONF_DIR, check_objective, known_keys
from .evaluation.summary import objective_value
from .rundir import FAILED_NAME, claim_run_dir, clean_errors, hydra_cli, hydra_run_dir
from .training import run

logging.getLogger("torchrl").setLevel(logging.WARNING)  # its per-buffer INFO lines break the progress bar

__all__ = ["main", "run"]


@hydra.main(version_base=None, config_path=CONF_DIR, config_name="train")
@clean_errors
def hydra_main(cfg: DictConfig) -> float:
    """One run; returns its ``objective`` (:func:`ris_thz.evaluation.summary.objective_value`) for a Hydra
    sweeper. A failed run returns nothing: it raises / exits non-zero (``clean_errors``)."""
    out_dir = cfg.out_dir or hydra_run_dir()
    run_cfg, state = cfg, None
    if cfg.get("resume"):  # the checkpoint is read safely and named as the user typed it, before any write
        state = load_checkpoint(cfg.resume, key="resume")
        refuse_resume_overrides()
        resume = Path(cfg.resume)
        out_dir = resume if resume.is_dir() else resume.parent
        run_cfg = OmegaConf.create(state.get("config") or {})  # the run continues with its own config
    objective = check_objective(run_cfg)  # before any write: a score the summary will not hold is refused
    # one run per dir: a running run's lock, or a dir holding another run (without overwrite=true), is refused
    with claim_run_dir(out_dir, overwrite=bool(cfg.get("overwrite")), resume=bool(cfg.get("resume"))):
        summary = run(cfg, out_dir, resume_state=state)
        (Path(out_dir) / FAILED_NAME).unlink(missing_ok=True)  # a resumed run that finished is no longer failed
    return objective_value(summary, objective)


def refuse_resume_overrides() -> None:
    """A resumed run continues with the config it started with (its checkpoint's), so any other override on the
    command line would be dropped silently: refuse it instead."""
    from hydra.core.hydra_config import HydraConfig

    try:
        task = list(HydraConfig.get().overrides.task)
    except ValueError:  # not under @hydra.main
        return
    extra = [o for o in task if o.split("=", 1)[0].lstrip("+~") != "resume"]
    if extra:
        raise ValueError(f"resume: a resumed run continues with the config it started with (its config.yaml); "
                         f"drop {' '.join(extra)} (to change settings, start a new run)")


main = hydra_cli(hydra_main, known_keys)  # Hydra's own errors as one line, exit code 2

if __name__ == "__main__":
    main()
