"""RIS-network coverage (ris_thz.experiments.routing): the tool's rows are the solvers' user rates, the 1 Gbps range
of binned users, the fig_routing verdicts on synthetic rows (both ways), its counts against the runner, and the
figure end to end at smoke scale (PNG, CSV, REPORT from the files alone)."""

from __future__ import annotations

import math
import shutil

import pytest
import torch

from ris_thz.beamforming import solve
from ris_thz.channel import make_generator, sample_channels
from ris_thz.experiments import estimate as E
from ris_thz.experiments import routing as rt
from ris_thz.experiments import runner
from ris_thz.experiments.coverage import ABOVE, CROSSES, NEVER
from ris_thz.experiments.report import FAILS, HOLDS, PARTLY, UNTESTABLE, assess_routing

torch.set_num_threads(1)


def test_coverage_rows_are_the_solvers_user_rates(tmp_path):
    opts = {"route": {"refine_iters": 10}, "fixed_chain": {"refine_iters": 10}}
    kept = {}
    rows = rt.coverage_rows(2, 2, seed=5, solver_options=opts, keep=kept, users=3, antennas=4, elements=16)
    assert len(rows) == len(rt.SCHEMES) * 2 * 3
    ch = sample_channels(rt.network_scenario(2, users=3, antennas=4, elements=16), 2, generator=make_generator(5))
    for scheme in ("route", "wmmse_no_ris"):
        bf = solve(scheme, ch, power=10.0, seed=5, **opts.get(scheme, {}))
        mine = torch.tensor([[r["throughput_gbps"] for r in rows if r["scheme"] == scheme and r["channel"] == b]
                             for b in range(2)], dtype=torch.float64)
        assert torch.allclose(mine.sum(-1), bf.sum_rate.double() * 12.0, rtol=1e-4)
        if scheme == "route":  # the route column is the solver's routes, its length the hop count
            for r in (r for r in rows if r["scheme"] == scheme):
                nodes = [int(x) for x in bf.info["routes"][r["channel"], r["user"]] if x >= 0]
                assert r["route"] == ">".join(map(str, nodes)) and r["hops"] == len(nodes)
    pos = ch.network.user_positions
    r0 = next(r for r in rows if r["channel"] == 1 and r["user"] == 2)
    assert r0["distance_m"] == pytest.approx(float(pos[1, 2, :2].norm()))
    table = {(e["num_ris"], e["scheme"]): e for e in rt.summary(rows)}
    share = sum(r["throughput_gbps"] >= 1.0 for r in rows if r["scheme"] == "route") / 6
    assert table[(2, "route")]["coverage"] == pytest.approx(share)
    assert sum(table[(2, "route")]["hops"].values()) == 6
    runner.write_csv(tmp_path / "c.csv", rt.FIELDS, rows)
    assert (tmp_path / "c.csv").read_text().splitlines()[0].split(",") == rt.FIELDS
    assert kept[2]["centres"] == ch.network.centres[:, :2].tolist()
    pytest.importorskip("matplotlib")
    assert rt.plot_routing(rt.summary(rows), kept, rows, tmp_path / "c.png").stat().st_size > 0


def test_the_learned_curve_is_the_routers_single_action_on_the_figures_channels(tmp_path):
    """figure.routing.learner=<run>: the rows are the router's held-out single action (the checkpoint's policy
    on these channels, as evaluate scores it), one row per user, hops -1 (no assigned route: not in the hop
    histogram)."""
    import dataclasses

    from ris_thz.agents.router import RouterConfig, RouterPolicy
    from ris_thz.checkpoint import save_checkpoint
    from ris_thz.evaluation.router import router_checkpoint_action

    torch.manual_seed(0)
    cfg = rt.network_scenario(2, users=3, antennas=4, elements=16)
    router = RouterConfig(precoder_steps=2, eval_precoder_steps=5)
    actor = RouterPolicy(router)
    save_checkpoint(tmp_path / "checkpoint.pt", {"config": {"scenario": dataclasses.asdict(cfg),
                                                            "network": dataclasses.asdict(router)},
                                                 "agent": {"actor": actor.state_dict()}})
    ch = sample_channels(cfg, 2, generator=make_generator(5))
    rows = rt.learned_router_rows(tmp_path, ch, cfg, 5)
    rate, _, _ = router_checkpoint_action(tmp_path, ch, device="cpu")
    mine = torch.tensor([[r["throughput_gbps"] for r in rows if r["channel"] == b] for b in range(2)],
                        dtype=torch.float64)
    assert len(rows) == 2 * 3 and {r["hops"] for r in rows} == {-1} and {r["route"] for r in rows} == {""}
    assert torch.allclose(mine.sum(-1), rate * cfg.bandwidth_hz / 1e9, rtol=1e-5)
    assert rt.summary(rows)[0]["hops"] == {} and rt.summary(rows)[0]["two_hop_share"] == 0.0


def _users(tp_by_distance: dict[float, list[float]]) -> list[dict]:
    return [{"distance_m": d, "throughput_gbps": v} for d, vs in tp_by_distance.items() for v in vs]


def test_user_range_is_the_crossing_of_the_binned_median():
    edges = [0.0, 4.0, 8.0, 12.0]  # centres 2, 6, 10
    # medians 5, 3, 0.5 -> 1 Gbps crossed between 6 m (3) and 10 m (0.5): 6 + (3 - 1) / 2.5 * 4 = 9.2 m
    rows = _users({1.0: [5, 9, 0.1], 5.0: [3, 2, 4], 11.0: [0.5, 0.2, 7]})
    rng, status = rt.user_range(rows, edges)
    assert status == CROSSES and rng == pytest.approx(9.2)
    # a user beyond the last edge joins the last bin, one before the first the first bin
    assert rt.user_range(rows + _users({30.0: [0.5]}), edges) == pytest.approx((9.2, CROSSES))
    assert rt.user_range(_users({1.0: [2], 11.0: [3]}), edges)[1] == ABOVE  # still covered at the last bin
    assert rt.user_range(_users({1.0: [0.2], 11.0: [0.3]}), edges)[1] == NEVER
    # an empty middle bin is dropped: centres 2 and 10, medians 3 and 0 -> 2 + 2/3 * 8
    assert rt.user_range(_users({1.0: [3], 11.0: [0.0]}), edges)[0] == pytest.approx(2 + 8 * 2 / 3)
    assert math.isnan(rt.user_range([], edges)[0])
    assert rt.range_text(9.2, CROSSES, edges) == "9.2 m" and rt.range_text(math.nan, NEVER, edges) == "< 2 m"


# ---- fig_routing's verdicts on synthetic rows -----------------------------------------------------------
PANEL = "paper_network room (walls layout, partition at x=10 m)"
CURVES = {"no RIS (WMMSE)": "wmmse_no_ris", "fixed chain (best per channel)": "fixed_chain",
          "routed (classical route)": "route"}
META = {"figure": {"name": "fig_routing", "threshold_gbps": 1.0, "routing": {"num_ris": [1, 2, 4]},
                   "panels": [{"label": PANEL, "curves": [{"label": c, "method": m} for c, m in CURVES.items()]
                               + [{"label": "routed (learned)", "method": rt.LEARNED}]}]}}


def synthetic(covered: dict, two_hop: dict, users: int = 20) -> list[dict]:
    """Rows of every curve at R = 1, 2, 4: ``covered[(method, R)]`` users of ``users`` at 2 Gbps (the others at
    0.5), ``two_hop[(method, R)]`` of the covered ones on a two-hop route."""
    rows = []
    for curve, method in CURVES.items():
        for R in (1, 2, 4):
            n, t = covered.get((method, R), 10), two_hop.get((method, R), 0)
            for u in range(users):
                hops = 2 if u < t else (1 if method != "wmmse_no_ris" else 0)
                rows.append({"panel": PANEL, "curve": curve, "method": method, "num_ris": R, "channel": u // 4,
                             "user": u % 4, "throughput_gbps": 2.0 if u < n else 0.5, "hops": hops,
                             "route": "0>1" if hops == 2 else ("0" if hops else ""), "x_m": 3.0 + u % 15,
                             "y_m": 0.0, "distance_m": 3.0 + u % 15, "solve_time_ms": 1.0})
    assert set(rows[0]) == set(runner.CSV_FIELDS["routing"])
    return rows


def claims_of(rows):
    out = {c["claim"].split("] ", 1)[1].split(" (")[0]: c for c in assess_routing(META, rows)}
    assert len(out) == 2
    return out["per-user routing recovers the two-hop advantage the fixed chain loses"], \
        out["routing never covers fewer users than the fixed chain"]


def test_the_routing_claim_holds_when_routing_covers_more_through_two_hop_routes():
    rows = synthetic({("route", 4): 14, ("fixed_chain", 4): 10}, {("route", 4): 4})
    claim, order = claims_of(rows)
    assert claim["verdict"] == HOLDS
    assert "R=4: coverage 0.70 vs 0.50 (+20 pts), two-hop routes 20 % of users" in claim["ours"]
    assert order["verdict"] == HOLDS and order["ours"] == "3 of 3 R values"


def test_the_routing_claim_fails_when_routing_only_ties_the_chain_on_one_hop_routes():
    claim, order = claims_of(synthetic({}, {}))
    assert claim["verdict"] == FAILS and "R=2: coverage 0.50 vs 0.50 (+0 pts), two-hop routes 0 %" in claim["ours"]
    assert order["verdict"] == HOLDS  # ties are not fewer
    # more coverage on one-hop routes is not the claim; two-hop routes without more coverage are part of it
    gain = claims_of(synthetic({("route", 2): 13}, {}))[0]
    assert gain["verdict"] == FAILS and "R=2: coverage 0.65 vs 0.50 (+15 pts), two-hop routes 0 %" in gain["ours"]
    assert claims_of(synthetic({}, {("route", 4): 3}))[0]["verdict"] == PARTLY
    assert claims_of(synthetic({("route", 4): 14}, {("route", 4): 1}))[0]["verdict"] == FAILS  # 5 % < 10 %
    # an R = 1 gain does not count (one RIS has no two-hop route); the chain ahead everywhere: ordering fails
    worse = synthetic({("route", 1): 15, ("fixed_chain", 2): 12, ("fixed_chain", 4): 12}, {})
    claim, order = claims_of(worse)
    assert claim["verdict"] == FAILS and order["verdict"] == FAILS and order["ours"] == "1 of 3 R values"
    only_r1 = [r for r in synthetic({}, {}) if r["num_ris"] == 1]
    assert claims_of(only_r1)[0]["verdict"] == UNTESTABLE


def test_the_learned_curve_is_absent_without_a_learner_and_named_in_the_table():
    lines = rt.table_lines(META, synthetic({}, {}))
    assert any("*routed (learned)*: no learned router configured" in line for line in lines)
    assert sum(line.startswith(f"| {PANEL} |") for line in lines) == 9  # 3 curves x 3 R
    task_list = [(0, None, type("C", (), {"method": m})) for m in [*CURVES.values(), rt.LEARNED]]
    assert rt.count_units(META["figure"], task_list) == 3 * 3
    with pytest.raises(ValueError, match="figure.routing.learner: "):
        cfg = rt.network_scenario(1, users=1, antennas=2, elements=4)
        rt.learned_router_rows("/nonexistent/run", sample_channels(cfg, 1, generator=make_generator(0)), cfg, 0)
    with pytest.raises(ValueError, match="figure.routing.num_ris: must be increasing integers >= 1"):
        rt.settings({"routing": {"num_ris": [4, 2]}})


# ---- the figure ---------------------------------------------------------------------------------------------
def test_routing_figure_counts_equal_the_solves_the_runner_makes(tmp_path, monkeypatch):
    solved = []
    real = rt.scheme_rows

    def counting(channels, scheme, cfg, seed, options=None):
        solved.append((scheme, channels.network.num_ris, channels.batch_size, dict(options or {})))
        return real(channels, scheme, cfg, seed, options)

    monkeypatch.setattr(rt, "scheme_rows", counting)
    monkeypatch.setattr(runner, "figure_meta", lambda *a, **k: {})
    common = ["figure.part=0"]  # no RIS (WMMSE): cheap
    runner.run_figure("fig_routing", "smoke", tmp_path, common, progress=False)
    parts = [p for p in E.figure_parts("fig_routing", "smoke", common) if p.part >= 0]
    solve_w = [w for p in parts for w in p.work if w.kind == "solve"]
    assert [(w.calls, w.units) for w in solve_w] == [(1, b) for _, _, b, _ in solved]
    assert [s[1] for s in solved] == [1, 2]  # smoke: R = 1, 2
    # every part: one solve per R (the learned curve none without a learner)
    all_parts = [p for p in E.figure_parts("fig_routing", "smoke", []) if p.part >= 0]
    assert [sum(w.kind == "solve" for w in p.work) for p in all_parts] == [2, 2, 2, 0]


def test_routing_figure_end_to_end_at_smoke_scale_and_replot_from_csv_only(tmp_path):
    from ris_thz.experiments.plotting import plot_figure
    from ris_thz.experiments.suite import replot

    out = tmp_path / "figs"
    fig_dir = runner.run_figure("fig_routing", "smoke", out, [], progress=False)
    meta, rows = runner.load_figure(fig_dir)
    assert {r["curve"] for r in rows} == set(CURVES)  # the learned curve is absent
    assert {(r["curve"], r["num_ris"]) for r in rows} == {(c, R) for c in CURVES for R in (1.0, 2.0)}
    assert len(rows) == 3 * 2 * 2 * 4  # curves x R x channels x users
    assert all(r["hops"] == 0 and r["route"] == "" for r in rows if r["method"] == "wmmse_no_ris")
    assert all(r["hops"] == len(r["route"].split(">")) for r in rows if r["route"])
    # every curve of the panel sees the same users per R (the same held-out channels)
    pos = {(r["curve"], r["num_ris"], r["channel"], r["user"]): (r["x_m"], r["y_m"]) for r in rows}
    assert all(pos[(c, R, b, k)] == pos[("no RIS (WMMSE)", R, b, k)] for (c, R, b, k) in pos)
    text = replot(out, "smoke").read_text()
    assert "## fig_routing" in text and "per-user routing recovers the two-hop advantage" in text
    assert "*routed (learned)*: no learned router configured" in text
    assert (fig_dir / "fig_routing.png").stat().st_size > 10_000
    clean = tmp_path / "clean" / "fig_routing"  # plotting reads only the CSV, figure.json and deployment.json
    clean.mkdir(parents=True)
    for f in ["routing.csv", "figure.json", "deployment.json"]:
        shutil.copy2(fig_dir / f, clean / f)
    plot_figure(clean)
    assert (clean / "fig_routing.png").stat().st_size > 10_000
    strip = lambda t: "\n".join(l for l in t.splitlines() if "replot=" not in l)  # noqa: E731
    assert strip(replot(clean.parent, "smoke").read_text()) == strip(text)
