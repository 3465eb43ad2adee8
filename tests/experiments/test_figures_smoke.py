"""End to end at smoke scale: CSV + PNG + REPORT entry; plots and report come from the files alone."""

import shutil

from ris_thz.experiments.plotting import plot_figure
from ris_thz.experiments.runner import load_figure, run_figure
from ris_thz.experiments.suite import makespan, replot, run_figures


def test_distance_figure_parts_end_to_end_and_replot_from_csv_only(tmp_path):
    out = tmp_path / "figs"
    common = ["figure.distances=[2,20]", "figure.drl_distances=[2,20]", "figure.bootstrap=20",
              "scenario_plots=false"]
    # two (panel, curve) parts, as the multirun form would write them: RZF without RIS and DRL two hops (a held-out
    # policy trained over this grid's [2, 20] m)
    for part in (0, 4):
        run_figure("fig_comparison", "smoke", out, common + [f"figure.part={part}"], progress=False)
    fig_dir = out / "fig_comparison"
    assert (fig_dir / "results.csv.part0").exists() and (fig_dir / "results.csv.part4").exists()
    meta, rows = load_figure(fig_dir)
    assert {r["curve"] for r in rows} == {"RZF without RIS (ZF infeasible for K>M)", "DRL, two hops"}
    assert all(r["throughput_gbps"] > 0 for r in rows)
    report = replot(out, "smoke")
    text = report.read_text()
    assert "## fig_comparison" in text and "two-hop DRL ~ +50 %" in text and "Coverage range" in text
    png = fig_dir / "fig_comparison.png"
    assert png.stat().st_size > 10_000

    # plotting reads only CSV + figure.json: drop everything else and re-plot in a fresh dir
    clean = tmp_path / "clean" / "fig_comparison"
    clean.mkdir(parents=True)
    for f in list(fig_dir.glob("results.csv*")) + [fig_dir / "figure.json"]:
        shutil.copy2(f, clean / f.name)
    del rows, meta
    plot_figure(clean)
    assert (clean / "fig_comparison.png").stat().st_size > 10_000
    again = replot(clean.parent, "smoke").read_text()
    strip = lambda t: "\n".join(l for l in t.splitlines() if "replot=" not in l)  # noqa: E731
    assert strip(again) == strip(text)


def test_steps_figure_writes_curves_png_and_report(tmp_path):
    out = tmp_path / "figs"
    fig_dir = run_figure("fig_lr", "smoke", out, [], progress=False)
    meta, rows = load_figure(fig_dir)
    assert {r["curve"] for r in rows} == {"lr=1e-2", "lr=1e-3", "lr=1e-4", "lr=1e-5"}
    assert (fig_dir / "scenario_scenario-paper.png").exists()
    text = replot(out, "smoke").read_text()
    assert (fig_dir / "fig_lr.png").exists()
    assert "lr = 1e-3 gives the best average reward" in text


def test_figures_in_worker_processes_equal_the_figures_run_in_this_process(tmp_path):
    """``jobs=2``: each figure computed whole in a spawned worker with one torch thread gives the same CSV rows
    as the in-process run (all but the measured solve times); the report covers both figures."""
    common = ["figure.part=0", "figure.distances=[2,20]", "figure.bootstrap=20", "scenario_plots=false"]
    names = ["fig_comparison", "fig_hardware"]  # part 0 of each: RZF without RIS; AO at ideal hardware
    for jobs in (1, 2):
        run_figures(names, "smoke", tmp_path / f"jobs{jobs}", common, progress=False, jobs=jobs)
    for name in names:
        serial, parallel = (load_figure(tmp_path / f"jobs{j}" / name)[1] for j in (1, 2))
        assert len(serial) == len(parallel) > 0
        drop = lambda rows: [{k: v for k, v in r.items() if k != "solve_time_ms"} for r in rows]  # noqa: E731
        assert drop(serial) == drop(parallel)
    report = (tmp_path / "jobs2" / "REPORT.md").read_text()
    assert "## fig_comparison" in report and "## fig_hardware" in report


def test_makespan_hands_each_task_to_the_first_free_worker():
    # 2 workers: [5], [4] -> 3 to the one free at 4 -> [5, 7] -> 3 to the one free at 5 -> [8, 7] -> [8, 10]
    assert makespan([5, 4, 3, 3, 3], 2) == 10
    assert makespan([5, 4, 3, 3, 3], 1) == 18 and makespan([5, 4, 3], 8) == 5
