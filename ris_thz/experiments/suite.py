"""The figure suite: which figures exist (``conf/experiment/fig_*.yaml``), running a selection of them, and
re-plotting PNGs + REPORT.md from their CSVs (also the merge step of a multirun)."""

from __future__ import annotations

import json
import shutil
import sys
import time
from pathlib import Path

from ..config import CONF_DIR
from .config import SCALES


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
    from .plotting import plot_figure
    from .report import write_report

    dirs = figure_dirs(root)
    for d in dirs:
        print(f"plot: {plot_figure(d)}")
    scales = {json.loads((d / "figure.json").read_text()).get("scale", scale) for d in dirs}
    report = write_report(Path(root), dirs, ",".join(sorted(scales)))
    print(f"report: {report}")
    return report


def run_figures(names: list[str], scale: str, out_root: Path, overrides: list[str], progress: bool = True) -> Path:
    """Compute, plot and report the given figures into ``out_root``; returns the REPORT.md path."""
    from .runner import run_figure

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
