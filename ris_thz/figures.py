"""Figures app: the paper's six figures (PNG + CSV + resolved configs) and REPORT.md.

    python -m ris_thz.figures                                   # all six at scale=quick -> runs/figures/<date>/
    python -m ris_thz.figures only=[fig_lr,fig_power]           # a selection
    python -m ris_thz.figures jobs=1                            # one figure after another in this process
    python -m ris_thz.figures scale=paper                       # the paper's budgets (cluster: see below)
    python -m ris_thz.figures only=[fig_comparison] scenario=paper_aperture    # any train/scenario override
    python -m ris_thz.figures replot=runs/figures/2026-01-01    # PNGs + REPORT.md from the CSVs, no solving
    python -m ris_thz.figures scale=paper estimate=true         # wall-time estimate (measured here), runs nothing
    python -m ris_thz.figures scale=paper estimate=counts       # the work counts only (no measurement)
    # paper scale on a cluster: one job per (panel, curve) of a figure (the experiment's sweeper params
    # sweep figure.part), then merge the jobs' CSV parts by re-plotting the multirun dir
    python -m ris_thz.figures -m +experiment=fig_comparison scale=paper device=cuda \\
        hydra/launcher=slurm hydra.launcher.partition=gpu          # conf/hydra/launcher/slurm.yaml (submitit_slurm)
    python -m ris_thz.figures replot=runs/multirun/figures/<date>/<time>
    # locally, the same multirun form with the basic launcher runs the jobs one after the other

By default the figures run side by side, one worker process per CPU core (``jobs=0``), each figure computed
whole in one worker with one torch thread; ``jobs=N`` sets the number.

Figure names are the files ``conf/experiment/fig_*.yaml``; the runner is :mod:`ris_thz.experiments.runner`,
plots :mod:`~ris_thz.experiments.plotting` (from CSVs only), the report :mod:`~ris_thz.experiments.report`.
"""

from __future__ import annotations

from pathlib import Path

import hydra
from omegaconf import DictConfig

from .config import CONF_DIR, known_keys
from .experiments import config as _schema  # noqa: F401  (registers figures_schema)
from .experiments.suite import replot, run_figures, select
from .rundir import FIGURES_MARKERS, claim_run_dir, clean_errors, hydra_cli, hydra_run_dir, prepare_run_dir
from .runtime import usable_cores

# figures-app options that are not passed on to each figure
APP_KEYS = ("only", "replot", "out_dir", "estimate", "overwrite", "jobs")


def task_overrides() -> list[str]:
    """The command line's overrides minus the app's own keys (they are not figure settings)."""
    from hydra.core.hydra_config import HydraConfig

    try:
        task = list(HydraConfig.get().overrides.task)
    except ValueError:
        return []
    return [o for o in task if o.split("=", 1)[0].lstrip("+~") not in APP_KEYS + ("scale",)]


def figure_jobs(jobs, figures: int) -> int:
    """``jobs``: an integer >= 0 (0 = one per CPU core this process may use), at most one per figure."""
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 0:
        raise ValueError(f"jobs: expected an integer >= 0 (0 = one per CPU core), got {jobs!r}")
    return max(1, min(jobs or usable_cores(), figures))


@hydra.main(version_base=None, config_path=CONF_DIR, config_name="figures")
@clean_errors
def hydra_main(cfg: DictConfig) -> None:
    if cfg.replot:
        replot(Path(cfg.replot), cfg.scale)
        return
    out = Path(cfg.out_dir) if cfg.out_dir else hydra_run_dir("runs/figures/latest")
    overrides = task_overrides()
    if cfg.figure is not None:  # +experiment=<name> given: that figure only (the multirun form)
        names = [cfg.figure.name]
        overrides = [o for o in overrides if not o.lstrip("+").startswith("experiment=")]
    else:
        names = select(list(cfg.only))
    jobs = figure_jobs(cfg.jobs, len(names))
    from .experiments.estimate import parse_mode, run_estimate

    if parse_mode(cfg.estimate):  # estimate=true|counts: the wall-time estimate only (estimate.csv / .json)
        run_estimate(names, cfg.scale, out, overrides, cfg.estimate, jobs=jobs)
        return
    # the dir collects figures: another run's results or a figure computed again there is refused unless
    # overwrite=true (replot= re-plots a dir); a running figures run's lock likewise
    with claim_run_dir(out, overwrite=bool(cfg.get("overwrite")), markers=(*FIGURES_MARKERS, *names),
                       run_markers=False):
        prepare_run_dir(out, cfg)
        run_figures(names, cfg.scale, out, overrides, jobs=jobs)


main = hydra_cli(hydra_main, known_keys)  # Hydra's own errors as one line, exit code 2 (like train / evaluate)

if __name__ == "__main__":
    main()
