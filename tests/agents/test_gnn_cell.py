"""The learner over the whole cell -- the sum-rate ascent direction (a brute-force autograd twin), the
unrolled ascent steps of the GNN, training channels spread over a distance range (reproducible, covering it)."""

from __future__ import annotations

import math

import pytest
import torch

from ris_thz.agents.gnn import make_gnn_actor
from ris_thz.beamforming.alignment import sum_rate_direction
from ris_thz.beamforming.wmmse import unrolled_wmmse
from ris_thz.channel import make_generator
from ris_thz.channel.config import ScenarioConfig
from ris_thz.channel.scenario import sample_channels, sample_over_distances
from ris_thz.envs import make_env
from ris_thz.system import cascaded_channel, sum_rate

from envcfg import env_cfg


def _random_problem(B=3, K=4, M=5, Ns=(6, 7), seed=0):
    gen = torch.Generator().manual_seed(seed)
    c = lambda *s: torch.randn(*s, dtype=torch.complex128, generator=gen)  # noqa: E731
    H, prev = [], M
    for n in Ns:
        H.append(c(B, n, prev))
        prev = n
    theta = [torch.exp(1j * 2 * math.pi * torch.rand(B, n, dtype=torch.float64, generator=gen)) for n in Ns]
    return H, c(B, K, prev), c(B, K, M), theta


@pytest.mark.parametrize("hop", [0, 1])
def test_sum_rate_direction_is_the_wirtinger_gradient(hop):
    """ln(2) dC/dtheta^* at fixed F against torch autograd of the sum rate (eq. sys_6), which stores
    2 dL/dz^* for a real loss of a complex leaf; every element, both hops, K = 4 interfering users."""
    H, g, w, theta = _random_problem()
    F = unrolled_wmmse(cascaded_channel(H, g, w, theta), 3).detach()
    leaf = [t.clone().requires_grad_(True) for t in theta]
    (sum_rate(cascaded_channel(H, g, w, leaf), F, 1.0).sum() * math.log(2)).backward()
    d = sum_rate_direction(H, g, w, theta, hop)
    torch.testing.assert_close(d, leaf[hop].grad / 2, rtol=1e-9, atol=1e-12)


def test_sum_rate_direction_single_user_is_the_alignment_direction():
    """K = 1 with MRT-like WMMSE: the direction is parallel (per element, positive real factor) to the
    alignment target conj(G conj(h)) of single-user alignment (Wu & Zhang 2019): a hand-derived special case."""
    H, g, w, theta = _random_problem(K=1, Ns=(6,))
    d = sum_rate_direction(H, g, w, theta, 0)
    h = cascaded_channel(H, g, w, theta)[:, 0]  # [B, M]
    G = (g[:, 0].unsqueeze(-1) * H[0])  # diag(g) H_1 [B, N, M]
    target = (G @ h.conj().unsqueeze(-1)).squeeze(-1).conj()
    ratio = d / target
    torch.testing.assert_close(ratio.imag, torch.zeros_like(ratio.imag), atol=1e-9, rtol=0)
    assert bool((ratio.real > 0).all())


def test_rate_steps_raise_the_sum_rate_untrained():
    """The unrolled ascent (rate_steps) on top of the same untrained network gives a higher mean sum rate on a
    multi-user i.i.d. problem (the steps are an optimiser, not decoration); the policy still runs at another K."""
    torch.manual_seed(0)
    cfg = env_cfg(hops=1, users=4, antennas=4, n=16, num_envs=32, seed=3, kind="iid",
                  normalization="none", keep_state=True, action_mode="phases", phases_precoder="wmmse3")
    env = make_env(cfg)
    td = env.reset()
    rates = []
    for steps in (0, 5):
        torch.manual_seed(1)
        actor = make_gnn_actor(env, dict(hidden=16, rate_steps=steps))
        actor.eval()
        with torch.no_grad():
            action = actor(td.clone()).get("action")
        from ris_thz.agents.exact import feasible_sum_rate

        rates.append(float(feasible_sum_rate(env.base_env, action).mean()))
    assert rates[1] > 1.05 * rates[0], rates
    env6 = make_env(env_cfg(hops=1, users=6, antennas=4, n=16, num_envs=2, seed=4, kind="iid",
                            normalization="none", keep_state=True, action_mode="phases", phases_precoder="rzf"))
    assert actor(env6.reset()).get("action").shape == (2, env6.base_env.action_dim)


def _cell():
    return ScenarioConfig(num_hops=1, users=2, ris_elements=4, element_model="aperture", direct_blockage_db=40.0)


def test_distance_range_draws_are_reproducible_and_cover_the_range():
    """Seeded draws repeat exactly; the group distances of many draws are uniform on [2, 20] (KS distance to the
    uniform CDF below the 1 % critical value 1.63 / sqrt(n)); the channels of a group are those of
    sample_channels at that distance (the layout moves with d)."""
    cfg = _cell()
    a = sample_over_distances(cfg, 16, [2.0, 20.0], generator=make_generator(5))
    b = sample_over_distances(cfg, 16, [2.0, 20.0], generator=make_generator(5))
    torch.testing.assert_close(a.g, b.g, rtol=0, atol=0)
    assert torch.equal(a.meta["distances_m"], b.meta["distances_m"])
    gen = make_generator(6)
    d = torch.cat([sample_over_distances(cfg, 8, [2.0, 20.0], generator=gen).meta["distances_m"].unique()
                   for _ in range(40)]).sort().values
    n = d.numel()
    assert n >= 300 and float(d.min()) >= 2.0 and float(d.max()) <= 20.0
    cdf = (d - 2.0) / 18.0
    ks = float(torch.maximum((torch.arange(1, n + 1) / n - cdf).abs(), (cdf - torch.arange(n) / n).abs()).max())
    assert ks < 1.63 / math.sqrt(n), ks
    # a group of one channel is sample_channels at its distance, generator for generator
    gen1, gen2 = make_generator(9), make_generator(9)
    one = sample_over_distances(cfg, 1, [4.0, 8.0], generator=gen1)
    d0 = float(one.meta["distances_m"][0])
    torch.rand(1, generator=gen2, dtype=torch.float64)  # the distance draw
    ref = sample_channels(ScenarioConfig(**{**_cell().__dict__, "distance_m": d0}), 1, generator=gen2)
    torch.testing.assert_close(one.g, ref.g)
    # far users get less: mean |g|^2 falls with the drawn distance (spreading loss, eq. sys_9)
    far = sample_over_distances(cfg, 32, [15.0, 20.0], generator=make_generator(1))
    near = sample_over_distances(cfg, 32, [2.0, 3.0], generator=make_generator(1))
    assert float(near.w.abs().square().mean()) > 10 * float(far.w.abs().square().mean())


def test_env_trains_over_the_distance_range():
    cfg = env_cfg(hops=1, users=2, antennas=4, n=4, num_envs=16, seed=0, kind="geometric",
                  scenario=dict(name="paper_aperture", element_model="aperture", direct_blockage_db=40.0),
                  normalization="none", keep_state=True, action_mode="phases")
    cfg.distance_range = [2.0, 20.0]
    env = make_env(cfg)
    g1 = env.reset().get(("channels", "g"))
    fixed = env_cfg(hops=1, users=2, antennas=4, n=4, num_envs=16, seed=0, kind="geometric",
                    scenario=dict(name="paper_aperture", element_model="aperture", direct_blockage_db=40.0),
                    normalization="none", keep_state=True, action_mode="phases")
    g0 = make_env(fixed).reset().get(("channels", "g"))
    power = lambda g: torch.view_as_complex(g.contiguous()).abs().square().mean((-2, -1))  # noqa: E731
    # fixed distance: one power level (up to fading); the range spans ~20 dB of spreading loss
    assert float(power(g1).max() / power(g1).min()) > 10 * float(power(g0).max() / power(g0).min())


def _train_cfg(tmp, *overrides):
    from hydra import compose, initialize_config_dir

    from ris_thz.config import CONF_DIR

    base = ["scenario=paper_aperture", "hop=1", "users=2", "antennas=4", "ris_elements=8", "network.hidden=16",
            "network.user_chains=2", "network.refine_steps=1", "network.rate_steps=1", "budget=smoke",
            "num_envs=4", "eval_schemes=[zf_wf,align]", "budget.eval_polish_iters=0", "budget.num_threads=1",
            f"out_dir={tmp}"]
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        return compose("train", overrides=[*base, *overrides])


def test_users_range_draws_are_seeded_cover_the_range_and_the_policy_runs_outside_it(tmp_path):
    """users_range=[2,4]: the K of every update comes from a seeded stream that covers {2, 3, 4} uniformly
    (chi-square on 600 draws, 1 % critical value 9.21 at 2 dof); a smoke run trains one policy over it, and
    that policy runs at K = 6 (outside the range) in evaluate, beside align, on the same channels."""
    from ris_thz.config import effective_config
    from ris_thz.evaluate import evaluate
    from ris_thz.train import run
    from ris_thz.training.sumrate import UsersRange

    cfg = effective_config(_train_cfg(tmp_path / "a", "users_range=[2,4]"))
    draws = [UsersRange(cfg, None, "cpu").generator for _ in range(2)]
    a = torch.randint(2, 5, (600,), generator=draws[0])
    b = torch.randint(2, 5, (600,), generator=draws[1])
    assert torch.equal(a, b)
    counts = torch.bincount(a - 2, minlength=3).double()
    chi2 = float(((counts - 200.0) ** 2 / 200.0).sum())
    assert chi2 < 9.21, counts
    summary = run(_train_cfg(tmp_path / "run", "users_range=[2,4]"), tmp_path / "run", progress=False)
    assert summary["policy_single_action"]["mean_sum_rate"] > 0
    from hydra import compose, initialize_config_dir

    from ris_thz.config import CONF_DIR

    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        ecfg = compose("evaluate", overrides=["scenario=paper_aperture", "hop=1", "users=6", "antennas=4",
                                              "ris_elements=8", "num_channels=4", "schemes=[rzf,policy]",
                                              "distances=[5,10]", f"checkpoint={tmp_path / 'run'}",
                                              f"out_dir={tmp_path / 'eval'}"])
    rows = evaluate(ecfg, tmp_path / "eval")["rows"]
    policy = [r for r in rows if r["scheme"] == "sumrate_heldout"]
    assert len(policy) == 8 and {r["distance_m"] for r in policy} == {5.0, 10.0}
    assert all(math.isfinite(r["sum_rate"]) and r["sum_rate"] > 0 for r in policy)


@pytest.mark.parametrize("override, message", [
    ("distance_range=[5,2]", "distance_range: must be null or \\[lo, hi\\]"),
    ("distance_range=[0,2]", "distance_range: must be null or \\[lo, hi\\]"),
    ("users_range=[0,3]", "users_range: must be null or \\[lo, hi\\]"),
    ("users_range=[2,4] agent=ddpg network=gnn", "users_range: must be null unless agent=sumrate"),
])
def test_range_keys_refuse_bad_values(tmp_path, override, message):
    from ris_thz.config import effective_config

    with pytest.raises(ValueError, match=message):
        effective_config(_train_cfg(tmp_path, *override.split()))


def test_training_summary_reports_equal_time_and_the_inference_cost(tmp_path):
    """The summary of a sumrate run: the single action's inference ms per channel (load / env build apart) and AO /
    align stopped at that time per channel, and the held-out result is the single action."""
    from ris_thz.train import run

    summary = run(_train_cfg(tmp_path, "eval_schemes=[zf_wf,ao]"), tmp_path, progress=False)
    single = summary["policy_single_action"]
    assert single["ms_per_channel"] > 0 and single["load_ms"] > 0
    eq = summary["equal_time"]
    assert eq["budget_ms_per_channel"] == single["ms_per_channel"]
    for name, key in (("ao", "iterations"), ("align", "rounds")):
        p = eq[name]
        assert p[key] >= 0 and p["mean_sum_rate"] > 0 and "ratio_to_ao" in p
        # the kept setting fits the budget, or it is the smallest one and says so
        assert p["within_budget"] == (p["ms_per_channel"] <= eq["budget_ms_per_channel"])
    assert summary["eval_refine_steps"] == 1
    ph = summary["phase_seconds"]  # the wall time of each phase; the schemes' shares fit inside the evaluation
    assert ph["train"] > 0 and ph["evaluate"] > 0 and {"zf_wf", "ao"} <= set(ph["schemes"])
    assert sum(v for k, v in ph["schemes"].items() if k != "sumrate_heldout") < ph["evaluate"]
    torch.testing.assert_close(torch.tensor(summary["schemes"]["sumrate_heldout"]["mean_sum_rate"]),
                               torch.tensor(single["mean_sum_rate"]))


def test_candidate_sum_rates_equal_the_rate_of_each_candidate_alone():
    """candidate_channels / candidate_sum_rates (H broadcast over the candidates) against cascaded_channel and
    the wmmse3 sum rate of every candidate one at a time: a brute-force twin, two hops."""
    from ris_thz.beamforming.alignment import candidate_channels, candidate_sum_rates

    H, g, w, _ = _random_problem(B=2, K=3, M=4, Ns=(5, 6))
    gen = torch.Generator().manual_seed(7)
    C = 4
    cands = [torch.exp(1j * 2 * math.pi * torch.rand(2, C, n, dtype=torch.float64, generator=gen)) for n in (5, 6)]
    h = candidate_channels(H, g, w, cands)
    rates = candidate_sum_rates(H, g, w, cands)
    for c in range(C):
        hc = cascaded_channel(H, g, w, [t[:, c] for t in cands])
        torch.testing.assert_close(h[:, c], hc, rtol=1e-12, atol=1e-12)
        torch.testing.assert_close(rates[:, c], sum_rate(hc, unrolled_wmmse(hc, 3), 1.0), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("select_chains", [8, 2])
def test_select_best_keeps_the_best_of_network_and_user_chains_at_inference_only(select_chains):
    """With select_best (eval mode) the single action's rate is >= the network's own and >= every user chain's
    (scored the way the env scores it, wmmse3), per channel; in train mode the output is the network's."""
    from ris_thz.agents.exact import feasible_sum_rate
    from ris_thz.beamforming.alignment import user_alignment
    from ris_thz.agents.gnn import read_channels

    cfg = env_cfg(hops=2, users=4, antennas=4, n=8, num_envs=16, seed=5, kind="iid", normalization="none",
                  keep_state=True, action_mode="phases", phases_precoder="wmmse3")
    env = make_env(cfg)
    td = env.reset()
    actions = {}
    for sel in (False, True):
        torch.manual_seed(2)
        actor = make_gnn_actor(env, dict(hidden=16, refine_steps=1, user_chains=2, select_best=sel,
                                         select_chains=select_chains))
        with torch.no_grad():
            actor.train()
            actions[sel, "train"] = actor(td.clone()).get("action")
            actor.eval()
            actions[sel, "eval"] = actor(td.clone()).get("action")
    torch.testing.assert_close(actions[True, "train"], actions[False, "train"], rtol=0, atol=0)
    net = feasible_sum_rate(env.base_env, actions[False, "eval"])
    best = feasible_sum_rate(env.base_env, actions[True, "eval"])
    assert bool((best >= net * (1 - 1e-5)).all()) and bool((best > net * (1 + 1e-3)).any())  # float32 ties
    # every user chain (2 rounds, the same chains the network computed) as an action of its own
    H, g, w, noise = read_channels(td, 2)
    chains, gains = user_alignment(H, g, w, 2)
    strongest = gains.argsort(-1, descending=True)[:, :min(select_chains, 4)]  # [B, m]: the chains that compete
    base = env.base_env
    from ris_thz.envs.layout import complex_to_features

    for j in range(strongest.shape[1]):
        pick = strongest[:, j]
        rows = torch.arange(pick.shape[0])
        act = torch.cat([complex_to_features(c[rows, pick], 1, base.cfg.layout) for c in chains], -1)
        assert bool((best >= feasible_sum_rate(base, act) * (1 - 1e-5)).all())
    with pytest.raises(ValueError, match="select_best: needs user_chains"):
        make_gnn_actor(env, dict(hidden=8, select_best=True))


@pytest.mark.parametrize("eval_precoder, expected", [("wmmse10", "wmmse10"), ("null", "wmmse3")])
def test_the_policy_is_served_with_its_evaluation_precoder(tmp_path, eval_precoder, expected):
    """agent.eval_precoder: the held-out F of the policy's phases is that precoder's (null: the training one,
    wmmse3), recomputed here from the returned phases; the phases themselves do not depend on it."""
    from ris_thz.channel import tx_power_w
    from ris_thz.channel.config import as_scenario_config
    from ris_thz.envs.solvers import precoder_for_phases
    from ris_thz.evaluation import heldout_channels
    from ris_thz.train import run
    from ris_thz.training import evaluate_policy

    cfg = _train_cfg(tmp_path, f"agent.eval_precoder={eval_precoder}", "eval_schemes=[]")
    run(cfg, tmp_path, progress=False)
    sc = as_scenario_config(cfg.scenario)
    ch = heldout_channels(sc, 6, 77, torch.device("cpu"))
    rate, F, phases = evaluate_policy(tmp_path, ch, refine_steps=1, noise_sigma=0.0)
    h = cascaded_channel(ch.H, ch.g, ch.w, phases)
    F_ref = precoder_for_phases(expected, h, tx_power_w(sc), ch.noise_power)
    torch.testing.assert_close(F, F_ref, rtol=1e-4, atol=1e-6 * float(F_ref.abs().max()))
    torch.testing.assert_close(rate.double(), sum_rate(h, F_ref, ch.noise_power).double().cpu(), rtol=1e-4, atol=0.0)


def test_a_short_run_of_the_default_learner_beats_theta_one_at_k32(tmp_path):
    """The default agent (sumrate + GNN, served with select_best and eval_precoder) after a smoke-sized run at
    the design card's K = 32, I = 2 (smaller arrays): its held-out single action beats RZF at theta = 1 by
    more than 1.5x and reaches at least 0.9 of align (means over 8 channels)."""
    from hydra import compose, initialize_config_dir

    from ris_thz.config import CONF_DIR
    from ris_thz.train import run

    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose("train", overrides=["hop=2", "users=32", "ris_elements=16", "budget=smoke", "num_envs=4",
                                          "budget.eval_channels=8", "eval_schemes=[rzf,align]",
                                          "budget.eval_polish_iters=0", "budget.num_threads=1",
                                          f"out_dir={tmp_path}"])
    assert cfg.agent.algorithm == "sumrate" and cfg.network.kind == "gnn" and cfg.network.select_best
    summary = run(cfg, tmp_path, progress=False)
    single = summary["policy_single_action"]
    assert single["ratio_to"]["rzf"] > 1.5, single["ratio_to"]
    assert single["ratio_to"]["align"] > 0.9, single["ratio_to"]
