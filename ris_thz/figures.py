"""Figures app: the paper's six figures (PNG + CSV + resolved configs) and REPORT.md.

    python -m ris_thz.figures                                   # all six at scale=quick -> runs/figures/<date>/
    python -m ris_thz.figures only=[fig_lr,fig_power]           # a selection
    python -m ris_thz.figures scale=paper                       # the paper's budgets (cluster: see below)
    python -m ris_thz.figures only=[fig_comparison] scenario=paper_aperture    # any train/scenario override
    python -m ris_thz.figures replot=runs/figures/2026-01-01    # PNGs + REPORT.md from the CSVs, no solving
    # paper scale on a cluster: one job per (panel, curve) of a figure (the experiment's sweeper params
    # sweep figure.part), then merge the jobs' CSV parts by re-plotting the multirun dir
    python -m ris_thz.figures -m +experiment=fig_comparison scale=paper device=cuda \\
        hydra/launcher=slurm hydra.launcher.partition=gpu          # conf/hydra/launcher/slurm.yaml (submitit_slurm)
    python -m ris_thz.figures replot=runs/multirun/figures/<date>/<time>
    # locally, the same multirun form with the basic launcher runs the jobs one after the other

Figure names are the files ``conf/experiment/fig_*.yaml``; the runner is :mod:`ris_thz.experiments.runner`,
plots :mod:`~ris_thz.experiments.plotting` (from CSVs only), the report :mod:`~ris_thz.experiments.report`.
"""

from __future__ import annotations

import shutil
import sys
import time
from pathlib import Path

import hydra
from omegaconf import DictConfig

from .config import CONF_DIR
from .experiments import config as _schema  # noqa: F401  (registers figures_schema)
from .experiments.config import SCALES
from .rundir import clean_errors, hydra_run_dir, prepare_run_dir

APP_KEYS = ("only", "replot", "out_dir")  # figures-app options that are not passed on to each figure


def known_figures() -> list[str]:
    return sorted(p.stem for p in (Path(CONF_DIR) / "experiment").glob("fig_*.yaml"))


def select(only: list[str]) -> list[str]:
    """The figures to run, in a fixed order; unknown names -> ValueError listing the known ones."""
    known = known_figures()
    unknown = [n for n in only if n not in known]
    if unknown:
        raise ValueError(f"only: unknown figure(s) {unknown}; known figures: {known}")
    return [n for n in known if not only or n in only]


def figure_dirs(root: Path) -> list[Path]:
    """Figure dirs below ``root`` (a figures dir, or a multirun dir whose jobs each hold parts of figures)."""
    root = Path(root)
    if not root.is_dir():
        raise ValueError(f"replot: {str(root)!r} is not a directory")
    dirs = sorted({p.parent for p in root.glob("*/figure.json")})
    if not dirs:  # multirun: <root>/<job>/<figure>/ -> merge the parts into <root>/<figure>/
        for meta in sorted(root.glob("*/*/figure.json")):
            target = root / meta.parent.name
            target.mkdir(exist_ok=True)
            for f in meta.parent.iterdir():
                if f.is_file():  # CSV parts keep their .partN names and are concatenated by load_figure
                    shutil.copy2(f, target / f.name)
            for png in meta.parent.glob("scenario_*.png"):
                shutil.copy2(png, target / png.name)
        dirs = sorted({p.parent for p in root.glob("*/figure.json")})
    if not dirs:
        raise ValueError(f"replot: no figure dirs (*/figure.json) below {str(root)!r}")
    return dirs


def replot(root: Path, scale: str = "?") -> Path:
    """Re-draw every figure's PNG and REPORT.md from the CSVs under ``root``."""
    from .experiments.plotting import plot_figure
    from .experiments.report import write_report

    dirs = figure_dirs(root)
    for d in dirs:
        print(f"plot: {plot_figure(d)}")
    import json

    scales = {json.loads((d / "figure.json").read_text()).get("scale", scale) for d in dirs}
    report = write_report(Path(root), dirs, ",".join(sorted(scales)))
    print(f"report: {report}")
    return report


def run_figures(names: list[str], scale: str, out_root: Path, overrides: list[str], progress: bool = True) -> Path:
    """Compute, plot and report the given figures into ``out_root``; returns the REPORT.md path."""
    from .experiments.runner import run_figure

    if scale not in SCALES:
        raise ValueError(f"scale: expected one of {list(SCALES)}, got {scale!r}")
    out_root.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    failed: dict[str, str] = {}
    for name in names:
        t = time.perf_counter()
        try:
            fig_dir = run_figure(name, scale, out_root, overrides, progress=progress)
        except Exception as err:  # one broken figure must not cost the others; reported at the end
            failed[name] = f"{type(err).__name__}: {err}"
            print(f"{name}: FAILED after {time.perf_counter() - t:.0f} s: {failed[name]}", file=sys.stderr)
            continue
        print(f"{name}: {time.perf_counter() - t:.0f} s -> {fig_dir}")
    report = replot(out_root, scale)
    print(f"all figures: {time.perf_counter() - t0:.0f} s")
    if failed:
        raise ValueError("figures failed: " + "; ".join(f"{k}: {v}" for k, v in failed.items()))
    return report


def task_overrides() -> list[str]:
    """The command line's overrides minus the app's own keys (they are not figure settings)."""
    from hydra.core.hydra_config import HydraConfig

    try:
        task = list(HydraConfig.get().overrides.task)
    except ValueError:
        return []
    return [o for o in task if o.split("=", 1)[0].lstrip("+~") not in APP_KEYS + ("scale",)]


@hydra.main(version_base=None, config_path=CONF_DIR, config_name="figures")
@clean_errors
def main(cfg: DictConfig) -> None:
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
    prepare_run_dir(out, cfg)
    run_figures(names, cfg.scale, out, overrides)


if __name__ == "__main__":
    main()
