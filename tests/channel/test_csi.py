"""Imperfect CSI: the estimate's statistics, design-on-estimate / score-on-truth in solve(), the
env and the evaluation, and that perfect CSI (csi_nmse = 0) changes no number."""

from __future__ import annotations

import math

import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import open_dict

from envcfg import env_cfg
from hydra_cache import compose_cached
from ris_thz.beamforming import solve
from ris_thz.channel import Channels, make_generator, sample_channels
from ris_thz.channel.config import ScenarioConfig
from ris_thz.channel.csi import (CSIConfig, as_csi_config, cascaded_power, csi_generator, estimate_channels,
                                 estimate_for, validate_csi)
from ris_thz.channel.scenario import tx_power_w
from ris_thz.config import CONF_DIR, effective_config, validate_evaluate_config
from ris_thz.envs import make_env, unwrap
from ris_thz.envs.solvers import precoder_for_phases
from ris_thz.evaluation import run_schemes, summarize
from ris_thz.system import cascaded_channel, sum_rate

torch.set_num_threads(1)


def aperture(hops=1, users=4, antennas=8, n=16, distance=5.0) -> ScenarioConfig:
    """paper_aperture's physics (aperture elements, direct link -40 dB) at small sizes."""
    return ScenarioConfig(num_hops=hops, users=users, antennas=antennas, ris_elements=n, distance_m=distance,
                          element_model="aperture", direct_blockage_db=40.0)


def channels_of(cfg: ScenarioConfig, batch: int, seed: int = 0) -> Channels:
    return sample_channels(cfg, batch, generator=make_generator(seed))


# ---- the estimate ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("model", ["gaussian", "cascaded"])
def test_zero_nmse_is_the_truth_itself(model):
    ch = channels_of(aperture(hops=2), 3)
    true, est = estimate_channels(ch, 0.0, model, csi_generator(0))
    assert true is ch and est is ch  # no draw, the same tensors
    assert estimate_for(ch, CSIConfig(0.0, model), seed=0) is ch


def test_gaussian_error_has_the_configured_nmse_per_link_and_is_unbiased():
    """Every link (H_1, H_2, each user's g_k and w_k) gets E ~ CN(0, nmse p): sum ||E||^2 / sum ||X||^2 = nmse
    and mean E / sqrt(nmse p) = 0. n entries of |CN(0,1)|^2 (Exp(1), variance 1): the ratio's relative std is
    ~1/sqrt(n); tolerance 5/sqrt(n) (5 sigma)."""
    nmse, B = 0.05, 256
    ch = channels_of(aperture(hops=2, n=16), B)
    _, est = estimate_channels(ch, nmse, "gaussian", csi_generator(3))
    links = [(ch.H[0], est.H[0], (-2, -1)), (ch.H[1], est.H[1], (-2, -1))]
    links += [(ch.g[:, k], est.g[:, k], (-1,)) for k in range(4)] + [(ch.w[:, k], est.w[:, k], (-1,)) for k in range(4)]
    for x, x_hat, dims in links:
        err = x_hat - x
        n = err.numel()
        ratio = float(err.abs().square().sum() / x.abs().square().sum()) / nmse
        assert abs(ratio - 1) < 5 / math.sqrt(n), ratio
        z = err / (nmse * x.abs().square().mean(dim=dims, keepdim=True)).sqrt()  # CN(0, 1) entries
        assert float(z.abs().square().mean()) == pytest.approx(1.0, abs=5 / math.sqrt(n))
        assert abs(complex(z.mean())) < 5 / math.sqrt(n)  # unbiased
    assert est.noise_power is ch.noise_power  # the BS knows sigma^2


@pytest.mark.parametrize("model", ["gaussian", "cascaded"])
def test_no_ris_estimate_has_only_the_direct_links_error(model):
    """I = 0: no hop and no user factor to corrupt, only w_k gets the error, NMSE ``nmse`` per user (ratio within
    5 / sqrt(n), n the entries: |CN(0,1)|^2 has unit variance)."""
    nmse, B = 0.1, 512
    ch = channels_of(aperture(hops=0, users=2, antennas=8), B)
    _, est = estimate_channels(ch, nmse, model, csi_generator(5))
    assert est.H == [] and est.g is ch.g
    for k in range(2):
        err = est.w[:, k] - ch.w[:, k]
        ratio = float(err.abs().square().sum() / ch.w[:, k].abs().square().sum()) / nmse
        assert abs(ratio - 1) < 5 / math.sqrt(err.numel()), ratio


def brute_cascaded(H: list[torch.Tensor], g: torch.Tensor) -> torch.Tensor:
    """The full cascaded tensor of every user, G_k[n_2, n_1, m] = g_k[n_2] H_2[n_2, n_1] H_1[n_1, m] (I = 2):
    h_k^T = sum_{n_2, n_1} theta_2[n_2] theta_1[n_1] G_k[n_2, n_1, :]. Returns [B, K, N_2 N_1 M]."""
    G = torch.einsum("bkp,bpq,bqm->bkpqm", g, H[1], H[0])
    return G.flatten(2)


def test_cascaded_power_is_the_brute_force_tensor_norm_and_the_phase_average():
    ch = channels_of(aperture(hops=2, users=3, antennas=2, n=4), 2)
    power, _ = cascaded_power(ch.H, ch.g)
    G = brute_cascaded(ch.H, ch.g)
    torch.testing.assert_close(power.squeeze(-1), G.abs().square().sum(-1), rtol=1e-5, atol=0)
    # ... = E_theta ||g_k^T Phi_2 H_2 Phi_1 H_1||^2 over uniform phases (Monte Carlo, 4000 draws: ~2 % std)
    from ris_thz.system import random_phases

    R = 4000
    rep = lambda t: t.repeat_interleave(R, 0)  # noqa: E731
    theta = random_phases(2 * R, [4, 4], generator=make_generator(1))
    h = cascaded_channel([rep(h_i) for h_i in ch.H], rep(ch.g), torch.zeros_like(rep(ch.w)), theta)
    mc = h.abs().square().sum(-1).view(2, R, 3).mean(1)
    torch.testing.assert_close(mc, power.squeeze(-1), rtol=0.1, atol=0)


@pytest.mark.parametrize("hops", [1, 2])
def test_cascaded_error_has_the_configured_nmse_on_each_users_cascaded_channel(hops):
    """The cascaded model's error on G_k (brute force: the full per-element tensor, over 3000 error draws of
    one channel) has NMSE nmse for every user; the chain H_i is known (unchanged); w_k gets NMSE nmse too."""
    nmse, R = 0.2, 3000
    one = channels_of(aperture(hops=hops, users=3, antennas=2, n=4), 1, seed=5)
    rep = Channels([h.repeat(R, 1, 1) for h in one.H], one.g.repeat(R, 1, 1), one.w.repeat(R, 1, 1), one.noise_power)
    _, est = estimate_channels(rep, nmse, "cascaded", csi_generator(0))
    for H_i, H_hat in zip(rep.H, est.H):
        assert H_hat is H_i
    if hops == 2:
        G, G_hat = brute_cascaded(rep.H, rep.g), brute_cascaded(est.H, est.g)
    else:
        G = (rep.g.unsqueeze(-1) * rep.H[0].unsqueeze(1)).flatten(2)  # diag(g_k) H_1
        G_hat = (est.g.unsqueeze(-1) * est.H[0].unsqueeze(1)).flatten(2)
    measured = (G_hat - G).abs().square().sum(-1).mean(0) / G[0].abs().square().sum(-1)  # [K]
    # ||E_k||^2 = sum_n |e_kn|^2 c_n: its relative std over draws is <= 1, so the mean of R is within 5/sqrt(R)
    torch.testing.assert_close(measured, torch.full_like(measured, nmse), rtol=5 / math.sqrt(R), atol=0)
    err_w = est.w - rep.w
    ratio = err_w.abs().square().sum((0, 2)) / rep.w.abs().square().sum((0, 2))
    torch.testing.assert_close(ratio, torch.full_like(ratio, nmse), rtol=5 / math.sqrt(R * 2), atol=0)
    assert abs(complex((est.g - rep.g).mean())) < 5 * float((est.g - rep.g).abs().square().mean().sqrt()) / math.sqrt(R)


def test_estimate_is_seeded_and_paired_across_nmse():
    """Same seed -> the same estimate; the error of nmse a is sqrt(a / b) times that of nmse b (shared
    normals: comparisons across nmse are paired)."""
    ch = channels_of(aperture(hops=1), 4)
    e1 = estimate_channels(ch, 0.01, "gaussian", csi_generator(7))[1]
    e2 = estimate_channels(ch, 0.01, "gaussian", csi_generator(7))[1]
    e3 = estimate_channels(ch, 0.04, "gaussian", csi_generator(7))[1]
    torch.testing.assert_close(e1.H[0], e2.H[0], rtol=0, atol=0)
    torch.testing.assert_close(e3.g - ch.g, 2 * (e1.g - ch.g), rtol=1e-5, atol=1e-12)


def test_bad_csi_settings_name_the_key():
    for bad in (-0.1, float("nan"), float("inf"), "x", True):
        with pytest.raises(ValueError, match=r"^csi_nmse: must be a finite number >= 0"):
            validate_csi(bad, "gaussian")
    with pytest.raises(ValueError, match=r"^csi.model: expected one of \['gaussian', 'cascaded'\], got 'white'"):
        as_csi_config({"nmse": 0.1, "model": "white"})


def compose_app(app: str, overrides):
    return compose_cached(app, overrides)


def test_config_short_key_reaches_csi_and_is_validated():
    cfg = compose_app("train", ["csi_nmse=0.01", "csi.model=cascaded", "budget=smoke"])
    assert cfg.csi.nmse == 0.01 and cfg.csi.model == "cascaded"
    assert effective_config(cfg).csi.nmse == 0.01  # resolved into the stored config
    assert compose_app("train", []).csi.nmse == 0.0  # default: perfect CSI
    with pytest.raises(ValueError, match=r"^csi_nmse: must be a finite number in \[0, 100\] \(linear NMSE"):
        effective_config(compose_app("train", ["csi_nmse=-1"]))
    with pytest.raises(ValueError, match=r"^csi.model: expected one of"):
        validate_evaluate_config(compose_app("evaluate", ["csi.model=white"]))
    from ris_thz.experiments.runner import compose as compose_figures  # registers the figures schema

    fig = compose_figures(["+experiment=fig_comparison", "csi_nmse=0.1"])
    assert fig.csi.nmse == 0.1  # a figure curve override works the same way ...
    from ris_thz.experiments.runner import csi_estimates

    ch = channels_of(aperture(), 2)  # ... and reaches the curve's channel set (the runner's one rule)
    torch.testing.assert_close(csi_estimates(fig, ch, 5).g, estimate_for(ch, CSIConfig(0.1), 5).g, rtol=0, atol=0)
    assert csi_estimates(compose_figures(["+experiment=fig_comparison"]), ch, 5) is None


# ---- solve(): design on the estimate, score on the truth --------------------------------------------------
def test_solve_designs_on_the_estimate_and_scores_on_the_truth():
    cfg = aperture(hops=1)
    ch = channels_of(cfg, 4)
    _, est = estimate_channels(ch, 0.1, "gaussian", csi_generator(0))
    P = tx_power_w(cfg)
    for name in ("zf_wf", "ao"):
        bf = solve(name, ch, power=P, seed=3, design_channels=est)
        on_est = solve(name, est, power=P, seed=3)  # the same design: it only depends on what the BS knows
        torch.testing.assert_close(bf.F, on_est.F, rtol=0, atol=0)
        torch.testing.assert_close(bf.phases[0], on_est.phases[0], rtol=0, atol=0)
        truth = sum_rate(cascaded_channel(ch.H, ch.g, ch.w, bf.phases), bf.F, ch.noise_tensor())
        torch.testing.assert_close(bf.sum_rate, truth)
        torch.testing.assert_close(bf.info["estimated_sum_rate"], on_est.sum_rate)
        assert not torch.allclose(bf.sum_rate, on_est.sum_rate)
    perfect = solve("ao", ch, power=P, seed=3)
    same = solve("ao", ch, power=P, seed=3, design_channels=estimate_for(ch, CSIConfig(0.0), 0))
    torch.testing.assert_close(same.sum_rate, perfect.sum_rate, rtol=0, atol=0)
    with pytest.raises(ValueError, match="^design_channels: sizes"):
        solve("zf_wf", ch, power=P, design_channels=est[:2])


def test_ao_scored_rate_falls_monotonically_with_the_error():
    """AO's scored rate on a seeded paper_aperture set (I = 1, K = 4, M = 8, N = 16, 5 m, 6 channels) falls with
    the error, paired (one error seed: the normals are scaled by sqrt(nmse)) and per channel. AO runs from the
    phases of its perfect-CSI solution (one start), so every nmse climbs the same basin: a multi-start AO's
    choice of basin varies by +-0.2 % of the rate from one start pool to the next, more than the 0.05 % that
    nmse = 1e-3 costs (measured; the loss table compares the default AO)."""
    cfg = aperture(hops=1, n=16, distance=5.0)
    ch = channels_of(cfg, 6)
    P = tx_power_w(cfg)
    start = solve("ao", ch, power=P, seed=0).phases
    options = dict(phases=start, restarts=1, theta_one_floor=False, tol=1e-6)
    for model in ("gaussian", "cascaded"):
        rates = torch.stack([solve("ao", ch, power=P, seed=0, **options,
                                   design_channels=estimate_for(ch, CSIConfig(nmse, model), 0)).sum_rate
                             for nmse in (0.0, 1e-3, 1e-2, 1e-1, 1.0)])
        means = rates.mean(1).tolist()
        assert all(a > b for a, b in zip(means, means[1:])), (model, means)
        assert bool((rates[:-1] >= rates[1:] - 1e-6).all()), (model, rates)


# ---- the environment: observation from the estimate, reward from the truth ---------------------------------
def csi_env(nmse=0.1, model="gaussian", seed=0, **env):
    cfg = env_cfg(hops=2, users=2, antennas=4, n=4, num_envs=3, seed=seed, kind="geometric",
                  scenario=dict(element_model="aperture", direct_blockage_db=40.0), normalization="none",
                  keep_state=True, **env)
    if nmse is not None:
        with open_dict(cfg):
            cfg.csi = {"nmse": nmse, "model": model}
    return make_env(cfg)


@pytest.mark.parametrize("mode", ["phases", "full"])
def test_env_observes_the_estimate_and_rewards_the_truth(mode):
    env = csi_env(0.1, action_mode=mode, observation="cascaded")
    base = unwrap(env)
    td = env.reset()
    true, est = base.channels(), base.estimated_channels()
    c = lambda key: torch.view_as_complex(td.get(("channels", key)).contiguous())  # noqa: E731
    torch.testing.assert_close(c("H_1"), est.H[0], rtol=0, atol=0)
    torch.testing.assert_close(c("g"), est.g, rtol=0, atol=0)
    assert not torch.allclose(c("g"), true.g)
    action = torch.rand(env.action_spec.shape, generator=make_generator(1)) * 2 - 1
    out = env.step(td.set("action", action))["next"]
    F = torch.view_as_complex(out.get(("prev_action", "F")).contiguous())
    theta = [torch.view_as_complex(out.get(("prev_action", f"theta_{i}")).contiguous()) for i in (1, 2)]
    reward = sum_rate(cascaded_channel(true.H, true.g, true.w, theta), F, true.noise_tensor())
    torch.testing.assert_close(out.get("reward").squeeze(-1), reward)
    h_est = cascaded_channel(est.H, est.g, est.w, theta)
    torch.testing.assert_close(torch.view_as_complex(out.get(("cascaded", "h_eff")).contiguous()), h_est)
    if mode == "phases":  # the closed-form precoder is designed on the estimate
        F_design = precoder_for_phases(base.cfg.phases_precoder, h_est, base.power, base._noise)
        torch.testing.assert_close(F, F_design)
    # the critic-free learner's objective is the same truth (ris_thz.agents.exact)
    from ris_thz.agents.exact import feasible_sum_rate

    env.reset()
    torch.testing.assert_close(feasible_sum_rate(base, action),
                               sum_rate(*_true_h_and_F(base, action), base._noise))


def _true_h_and_F(base, action):
    F, theta, h = base.project(action, base._F, base._theta)
    true = base.channels()
    return cascaded_channel(true.H, true.g, true.w, theta), F


def test_env_true_channels_and_actions_do_not_depend_on_the_error():
    """Same seed: the same true channels and initial actions whatever csi_nmse (the error has its own stream);
    nmse = 0 gives every output of the env without CSI, bit for bit."""
    outs = {}
    for nmse in (None, 0.0, 0.3):
        env = csi_env(nmse, seed=4)
        tds = [env.reset()]
        base = unwrap(env)
        chans = [base.channels()]
        a = torch.rand(env.action_spec.shape, generator=make_generator(2)) * 2 - 1
        tds.append(env.step(tds[0].set("action", a))["next"])
        tds.append(env.reset())
        chans.append(base.channels())
        outs[nmse] = (tds, chans)
    for (t0, c0), (t1, c1) in [(outs[None], outs[0.0]), (outs[None], outs[0.3])]:
        for a, b in zip(c0, c1):
            torch.testing.assert_close(a.g, b.g, rtol=0, atol=0)
            torch.testing.assert_close(a.H[1], b.H[1], rtol=0, atol=0)
        torch.testing.assert_close(t0[0].get(("prev_action", "F")), t1[0].get(("prev_action", "F")), rtol=0, atol=0)
    for a, b in zip(outs[None][0], outs[0.0][0]):
        for key in a.keys(True, True):
            torch.testing.assert_close(a.get(key), b.get(key), rtol=0, atol=0)


def test_env_estimate_is_static_within_an_episode_and_resumes_exactly():
    env = csi_env(0.2)
    base = unwrap(env)
    td = env.reset()
    est0 = base.estimated_channels().g.clone()
    a = torch.rand(env.action_spec.shape, generator=make_generator(2)) * 2 - 1
    td = env.step(td.set("action", a))["next"]
    torch.testing.assert_close(base.estimated_channels().g, est0, rtol=0, atol=0)  # drawn once per channel draw
    state = base.run_state()
    after = [env.reset().get(("channels", "g")) for _ in range(2)]
    base.load_run_state(state)
    again = [env.reset().get(("channels", "g")) for _ in range(2)]
    for x, y in zip(after, again):
        torch.testing.assert_close(x, y, rtol=0, atol=0)


def test_pool_estimates_are_what_the_policy_env_observes():
    cfg = env_cfg(hops=1, users=2, antennas=4, n=4, num_envs=3, kind="geometric", normalization="none",
                  keep_state=True)
    pool = channels_of(as_scenario(cfg), 3)
    est = estimate_for(pool, CSIConfig(0.1, "cascaded"), seed=1)
    env = make_env(cfg, channels=pool, estimates=est)
    td = env.reset()
    torch.testing.assert_close(torch.view_as_complex(td.get(("channels", "g")).contiguous()), est.g, rtol=0, atol=0)
    torch.testing.assert_close(unwrap(env).channels().g, pool.g, rtol=0, atol=0)


def as_scenario(cfg):
    from ris_thz.channel.config import as_scenario_config

    return as_scenario_config(cfg.scenario)


# ---- evaluation ---------------------------------------------------------------------------------------------
def test_run_schemes_under_csi_names_the_setting_and_matches_solve():
    cfg = aperture(hops=1)
    ch = channels_of(cfg, 4)
    csi = CSIConfig(0.05, "gaussian")
    est = estimate_for(ch, csi, seed=9)
    rows = run_schemes(ch, ["zf_wf"], power=tx_power_w(cfg), seed=9, estimates=est, csi=csi)
    direct = solve("zf_wf", ch, power=tx_power_w(cfg), generator=make_generator(9), design_channels=est)
    assert [r["sum_rate"] for r in rows] == pytest.approx(direct.sum_rate.double().tolist())
    assert {(r["csi_nmse"], r["csi_model"]) for r in rows} == {(0.05, "gaussian")}
    perfect = run_schemes(ch, ["zf_wf"], power=tx_power_w(cfg), seed=9)
    assert {r["csi_model"] for r in perfect} == {"perfect"}
    summary = summarize(rows + perfect)  # two CSI settings are never averaged together
    assert len(summary) == 2 and {s["csi_model"] for s in summary} == {"gaussian", "perfect"}


def test_evaluate_app_designs_every_scheme_on_one_seeded_estimate(tmp_path):
    import csv
    import json

    from ris_thz.evaluate import evaluate
    from ris_thz.evaluation import heldout_channels

    cfg = compose_app("evaluate", ["hop=1", "users=2", "ris_elements=8", "num_channels=3", "schemes=[zf_wf]",
                                   "csi_nmse=0.1", "csi.model=cascaded"])
    evaluate(cfg, tmp_path)
    rows = list(csv.DictReader(open(tmp_path / "results.csv")))
    assert {(float(r["csi_nmse"]), r["csi_model"]) for r in rows} == {(0.1, "cascaded")}
    assert json.loads((tmp_path / "summary.json").read_text())["csi"] == {"csi_nmse": 0.1, "csi_model": "cascaded"}
    from ris_thz.channel.config import as_scenario_config

    sc = as_scenario_config(cfg.scenario)
    ch = heldout_channels(sc, 3, cfg.seed, "cpu")
    direct = solve("zf_wf", ch, power=tx_power_w(sc), generator=make_generator(cfg.seed),
                   design_channels=estimate_for(ch, CSIConfig(0.1, "cascaded"), cfg.seed))
    assert [float(r["sum_rate"]) for r in rows] == pytest.approx(direct.sum_rate.double().tolist())
    perfect = solve("zf_wf", ch, power=tx_power_w(sc), generator=make_generator(cfg.seed))
    assert not torch.allclose(direct.sum_rate, perfect.sum_rate)


def test_gauss_markov_channels_get_a_fresh_estimate_every_step():
    """channel_process=gauss_markov: the channel changes every step, so does its estimate (observed); sum_rate is
    the truth's of the channel the action was taken on (theta_one reward baseline designed on the estimate too)."""
    cfg = env_cfg(hops=1, users=2, antennas=4, n=4, num_envs=3, channel_process="gauss_markov", normalization="none",
                  keep_state=True, reward_baseline="theta_one")
    with open_dict(cfg):
        cfg.csi = {"nmse": 0.1, "model": "gaussian"}
    env = make_env(cfg)
    base = unwrap(env)
    td = env.reset()
    for step in range(2):
        before, true = base.estimated_channels().g.clone(), base.channels()
        action = torch.rand(env.action_spec.shape, generator=make_generator(step)) * 2 - 1
        td = env.step(td.set("action", action))["next"]
        F = torch.view_as_complex(td.get(("prev_action", "F")).contiguous())
        theta = [torch.view_as_complex(td.get(("prev_action", "theta_1")).contiguous())]
        torch.testing.assert_close(td.get("sum_rate"),
                                   sum_rate(cascaded_channel(true.H, true.g, true.w, theta), F, true.noise_tensor()))
        assert not torch.equal(before, base.estimated_channels().g)
        torch.testing.assert_close(torch.view_as_complex(td.get(("channels", "g")).contiguous()),
                                   base.estimated_channels().g, rtol=0, atol=0)
