"""The figure suite: which figures exist (``conf/experiment/fig_*.yaml``), running a selection of them, and
re-plotting PNGs + REPORT.md from their CSVs (also the merge step of a multirun)."""

from __future__ import annotations

import contextlib
import json
import shutil
import sys
import time
from pathlib import Path

from ..config import CONF_DIR
from .config import SCALES


# figures that need an optional extra: run only when named in `only=` (never by the default `make figures`), and
# refused there in one line when the extra is missing
EXTRA_FIGURES = {"fig_raytraced": "raytrace"}


def known_figures() -> list[str]:
    return sorted(p.stem for p in (Path(CONF_DIR) / "experiment").glob("fig_*.yaml"))


def select(only: list[str]) -> list[str]:
    """The figures to run, in a fixed order; unknown names -> ValueError listing the known ones. An empty
    ``only`` is every figure but :data:`EXTRA_FIGURES`; a named one of those needs its extra installed."""
    known = known_figures()
    unknown = [n for n in only if n not in known]
    if unknown:
        raise ValueError(f"only: unknown figure(s) {unknown}; known figures: {known}")
    if "fig_raytraced" in only:
        from .raytraced import require_ray_tracer

        require_ray_tracer()
    return [n for n in known if n in only or (not only and n not in EXTRA_FIGURES)]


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


def run_figures(names: list[str], scale: str, out_root: Path, overrides: list[str], progress: bool = True,
                jobs: int = 1) -> Path:
    """Compute, plot and report the given figures into ``out_root``; returns the REPORT.md path.

    ``jobs`` > 1: the figures run in that many worker processes, largest first; each figure is computed whole in
    one worker, into its own directory. Every figure runs with one torch thread (:func:`_one_thread`), so the
    numbers are the same for every ``jobs``."""
    if scale not in SCALES:
        raise ValueError(f"scale: expected one of {list(SCALES)}, got {scale!r}")
    out_root.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    jobs = min(jobs, len(names))
    failed: dict[str, str] = {}
    with _one_thread():  # here and in every worker: the learned curves depend on the reduction order
        results = (_run_parallel(names, scale, out_root, overrides, jobs, progress) if jobs > 1
                   else (_run_one(name, scale, out_root, overrides, progress) for name in names))
        for name, seconds, fig_dir, error in results:
            if error is not None:  # one broken figure must not cost the others; reported at the end
                failed[name] = error
                print(f"{name}: FAILED after {seconds:.0f} s: {error}", file=sys.stderr)
            else:
                print(f"{name}: {seconds:.0f} s -> {fig_dir}")
    report = replot(out_root, scale)
    print(f"all figures: {time.perf_counter() - t0:.0f} s")
    if failed:
        raise ValueError("figures failed: " + "; ".join(f"{k}: {v}" for k, v in failed.items()))
    return report


def _run_one(name: str, scale: str, out_root: Path, overrides: list[str], progress: bool
             ) -> tuple[str, float, Path | None, str | None]:
    """One figure: (name, seconds, its dir or None, the error or None)."""
    from .runner import run_figure

    t = time.perf_counter()
    try:
        fig_dir = run_figure(name, scale, out_root, overrides, progress=progress)
    except Exception as err:
        return name, time.perf_counter() - t, None, f"{type(err).__name__}: {err}"
    return name, time.perf_counter() - t, fig_dir, None


@contextlib.contextmanager
def _one_thread():
    """One torch intra-op thread while the figures are computed, in this process and in every worker, so that a
    figure's numbers do not depend on ``jobs`` or on the machine's core count: a training run's float reductions,
    and with them a learned curve, change with the thread count (classical curves do not). ``jobs`` workers with
    torch's default thread count each would also oversubscribe the cores (MKL's small solves then spend their
    time synchronising, docs/speed.md)."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


def _worker_start() -> None:
    import torch

    torch.set_num_threads(1)  # as _one_thread


def largest_first(names: list[str], scale: str, overrides: list[str]) -> list[str]:
    """The order the workers take the figures in: most solver / training calls first."""
    from .runner import compose_figure, count_units

    units = {name: count_units(compose_figure(name, scale, overrides).figure) for name in names}
    return sorted(names, key=lambda n: -units[n])


def makespan(seconds: list[float], jobs: int) -> float:
    """Wall time of tasks taking ``seconds``, handed in this order to whichever of ``jobs`` workers is free."""
    free = [0.0] * max(1, jobs)
    for s in seconds:
        free[free.index(min(free))] += s
    return max(free)


def _run_parallel(names: list[str], scale: str, out_root: Path, overrides: list[str], jobs: int, progress: bool):
    """:func:`_run_one` for every figure in ``jobs`` spawned workers, the figure with the most solver / training
    calls first (a long figure started last would finish alone); yields in order of completion."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from tqdm.auto import tqdm

    order = largest_first(names, scale, overrides)  # composes every figure here: bad overrides fail before any work
    with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn"), initializer=_worker_start) as pool:
        futures = [pool.submit(_run_one, name, scale, out_root, overrides, False) for name in order]
        with tqdm(total=len(futures), desc=f"figures ({jobs} jobs)", disable=not progress, dynamic_ncols=True) as bar:
            for future in as_completed(futures):
                bar.update()
                yield future.result()
