"""The wideband env and learners: band-rate reward of frequency-flat (tied) phases, observation of a
subcarrier subset, RIS hardware on the tied phases, the sumrate GNN's gradient, the train / evaluate configs, and
S = 1 = the narrowband env."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from envcfg import env_cfg
from hydra import compose, initialize_config_dir

from hydra_cache import compose_cached
from ris_thz.agents.exact import sumrate_step
from ris_thz.agents.gnn import make_gnn_actor
from ris_thz.beamforming.wideband import band_phases, band_rate
from ris_thz.channel import ScenarioConfig, make_generator, sample_channels
from ris_thz.config import CONF_DIR, effective_config, validate_evaluate_config
from ris_thz.envs import make_env, unwrap
from ris_thz.envs.ris_env import observed_subcarriers
from ris_thz.evaluation.wideband import run_wideband_schemes, wideband_heldout, wideband_random_search
from ris_thz.system import cascaded_channel, phase_levels, tie_phases, user_rates

torch.set_num_threads(1)
WIDE = dict(subcarriers=4, placement="ends", ris_tilt_deg=20.0)


def wide_env(S: int = 4, observation: str = "center", num_envs: int = 3, scenario: dict | None = None, **env):
    cfg = env_cfg(hops=1, users=2, antennas=4, n=8, num_envs=num_envs, kind="geometric",
                  scenario={**WIDE, "subcarriers": S, **(scenario or {})}, action_mode="phases",
                  wideband_observation=observation, keep_state=True, normalization="none", **env)
    return make_env(cfg)


def step(env, seed: int = 1):
    td = env.reset()
    gen = torch.Generator().manual_seed(seed)
    a = 2 * torch.rand(env.action_spec.shape, generator=gen) - 1
    return td, a, env.step(td.set("action", a))["next"]


def test_s1_is_the_narrowband_env_and_ignores_the_wideband_observation_key():
    """S = 1: reward = sum rate of the projected action (eq. sys_6), bit for bit; keys keep their narrowband
    shapes, and env.wideband_observation changes nothing."""
    outs = []
    for mode in ("center", "edges", "all"):
        env = wide_env(S=1, observation=mode)
        td, a, nxt = step(env)
        base = unwrap(env)
        F, theta, h = base.project(a)
        ch = base.channels()
        assert "subcarriers" not in ch.meta and ch.batch_size == 3
        assert torch.equal(nxt["reward"].squeeze(-1), user_rates(cascaded_channel(ch.H, ch.g, ch.w, theta), F,
                                                                  ch.noise_tensor()).sum(-1))
        assert nxt["channels", "H_1"].shape == (3, 8, 4, 2) and nxt["prev_action", "F"].shape == (3, 4, 2, 2)
        outs.append(nxt)
    for other in outs[1:]:
        assert torch.equal(other["observation"], outs[0]["observation"])
        assert torch.equal(other["reward"], outs[0]["reward"])


def test_wideband_reward_is_the_band_rate_of_tied_phases():
    env = wide_env(S=4)
    td, a, nxt = step(env)
    base = unwrap(env)
    F, theta, h = base.project(a)
    ch = base.channels()
    assert ch.batch_size == 12 and ch.meta["subcarriers"] == 4 and F.shape == (12, 4, 2) and theta[0].shape == (3, 8)
    rows = [tie_phases(t, 4) for t in theta]  # every subcarrier row of env b carries theta_b
    assert torch.equal(h, cascaded_channel(ch.H, ch.g, ch.w, rows))
    rate, per_sub = band_rate(ch, rows, F)
    torch.testing.assert_close(nxt["reward"].squeeze(-1), rate.to(torch.float32), rtol=1e-5, atol=0)
    torch.testing.assert_close(nxt["sum_rate"], rate.to(torch.float32), rtol=1e-5, atol=0)
    torch.testing.assert_close(nxt["throughput"], rate.to(torch.float32) * 12e9, rtol=1e-5, atol=0)
    assert nxt["user_rates"].shape == (3, 2)
    torch.testing.assert_close(nxt["user_rates"].sum(-1), rate.to(torch.float32), rtol=1e-5, atol=0)
    assert not torch.allclose(per_sub[:, 0], per_sub[:, -1])  # the subcarriers do differ (squint)
    # the observed (centre) subcarrier's channels and the realised profile
    assert torch.equal(torch.view_as_complex(nxt["channels", "H_1"].contiguous()), ch.H[0][2::4])
    assert torch.equal(torch.view_as_complex(nxt["prev_action", "theta_1"].contiguous()), theta[0])


def numpy_zf_wf_band_rate(band, phases_rows, power: float) -> np.ndarray:
    """(1 / S) sum_s sum_k log2(1 + p_ks / (sigma^2 ||pinv_k||^2)) per realisation: ZF (pseudo-inverse
    directions) with water-filling p_ks = max(0, mu - sigma^2 ||pinv_k||^2), sum_k p_ks = P (mu by bisection), on
    every subcarrier row, in numpy (the test's own twin of zf_wf and the band rate)."""
    S = band.meta["subcarriers"]
    H, g, w = band.H[0].numpy(), band.g.numpy(), band.w.numpy()
    th = phases_rows[0].numpy()
    out = np.zeros(w.shape[0])
    for r in range(w.shape[0]):
        h = g[r] @ np.diag(th[r]) @ H[r] + w[r]
        inv = band.noise_power * np.sum(np.abs(np.linalg.pinv(h)) ** 2, axis=0)  # sigma^2 ||pinv_k||^2
        lo, hi = 0.0, power + inv.max()
        for _ in range(200):
            mu = 0.5 * (lo + hi)
            lo, hi = (mu, hi) if np.maximum(mu - inv, 0).sum() < power else (lo, mu)
        out[r] = np.log2(1 + np.maximum(mu - inv, 0) / inv).sum()
    return out.reshape(-1, S).mean(1)


def random_profile(band, seed: int):
    """The first profile wideband_random_search draws with ``seed`` (tries = 1): phi ~ U[0, 2 pi)^N."""
    gen = make_generator(seed)
    B, N = band.batch_size // band.meta["subcarriers"], band.ris_elements[0]
    return [torch.polar(torch.ones(B, N), 2 * torch.pi * torch.rand(B, N, generator=gen)).to(band.dtype)]


def test_ttd_env_rewards_the_true_time_delay_profile_and_random_search_follows():
    """scenario.ris_ttd: the env's rows are the TTD elements' phases of its action (beamforming.wideband.band_phases
    with ris_ttd: unwrapped at f_c, scaled by f_s / f_c), the centre subcarrier keeps the action's phase, and the
    reward is their band rate; random search on a TTD RIS scores TTD profiles (different rates from flat ones);
    the key needs subcarriers > 1 and ideal hardware."""
    env = wide_env(S=4, scenario={"ris_ttd": True})
    td, a, nxt = step(env)
    base = unwrap(env)
    F, theta, h = base.project(a)
    ch = base.channels()
    rows = band_phases(theta, ch, ris_ttd=True)
    assert torch.equal(h, cascaded_channel(ch.H, ch.g, ch.w, rows))
    assert not torch.allclose(rows[0], tie_phases(theta[0], 4))  # not frequency-flat
    torch.testing.assert_close(rows[0].view(3, 4, -1).abs(), torch.ones(3, 4, 8), rtol=0, atol=1e-5)
    rate, _ = band_rate(ch, rows, F)
    torch.testing.assert_close(nxt["reward"].squeeze(-1), rate.to(torch.float32), rtol=1e-5, atol=0)
    band, _ = wideband_heldout(ScenarioConfig(kind="geometric", num_hops=1, users=2, antennas=4, ris_elements=8,
                                              **WIDE), 3, 0, "cpu")
    # one profile, flat and TTD-realised: each rate is the numpy ZF-WF band rate of that profile's rows
    theta = random_profile(band, 0)
    for ttd in (False, True):
        rate, _ = wideband_random_search(band, 1, power=1.0, seed=0, ris_ttd=ttd)
        want = numpy_zf_wf_band_rate(band, band_phases(theta, band, ris_ttd=ttd), 1.0)
        np.testing.assert_allclose(rate.numpy(), want, rtol=1e-4)
    with pytest.raises(ValueError, match="ris_ttd"):
        wide_env(S=1, scenario={"ris_ttd": True})
    with pytest.raises(ValueError, match="ris_ttd"):
        wide_env(S=4, scenario={"ris_ttd": True, "phase_bits": 2})


@pytest.mark.parametrize("mode, observed", [("edges", [0, 2, 3]), ("all", [0, 1, 2, 3])])
def test_observed_subcarrier_axis(mode, observed):
    assert observed_subcarriers(4, mode) == observed and observed_subcarriers(4, "center") == [2]
    env = wide_env(S=4, observation=mode)
    td, _, nxt = step(env)
    n = len(observed)
    assert nxt["channels", "H_1"].shape == (3, n, 8, 4, 2) and nxt["channels", "w"].shape == (3, n, 2, 4, 2)
    assert nxt["prev_action", "F"].shape == (3, n, 4, 2, 2) and nxt["channels", "noise_power"].shape == (3,)
    assert nxt["observation"].shape[-1] == 2 * 4 * 2 * n + 2 * 8 + n * 2 * (8 * 4 + 2 * 8 + 2 * 4)
    ch = unwrap(env).channels()
    got = torch.view_as_complex(nxt["channels", "g"].contiguous())
    assert torch.equal(got, ch.g.view(3, 4, 2, 8)[:, observed])


def test_phase_bits_apply_to_the_tied_phases():
    env = wide_env(S=4, scenario=dict(phase_bits=1))
    td, a, nxt = step(env)
    base = unwrap(env)
    _, theta, h = base.project(a)
    levels = phase_levels(1)  # exactly the two realisable levels +1, -1 (= exp(j pi) in float32)
    prev = torch.view_as_complex(nxt["prev_action", "theta_1"].contiguous())
    for t in (theta[0], prev):
        assert bool(((t == levels[0]) | (t == levels[1])).all())
    assert torch.equal(h, cascaded_channel(base._H, base._g, base._w, [tie_phases(theta[0], 4)]))
    # the wideband designs / band_phases realise the hardware too
    band, _ = wideband_heldout(ScenarioConfig(num_hops=1, users=2, antennas=4, ris_elements=8, phase_bits=1, **WIDE),
                               2, 0, "cpu")
    rows = band_phases([torch.polar(torch.ones(2, 8), torch.rand(2, 8) * 6.28)], band)[0]
    assert set(rows.real.unique().tolist()) <= {-1.0, 1.0} and rows.shape == (8, 8)


@pytest.mark.parametrize("mode", ["center", "edges"])
def test_sumrate_gnn_gradient_flows_on_the_band_rate(mode):
    env = wide_env(S=4, observation=mode, phases_precoder="wmmse3")
    actor = make_gnn_actor(env, dict(hidden=16, layers=1, refine_steps=1, user_chains=2))
    opt = torch.optim.SGD(actor.parameters(), lr=0.0)
    loss, rate, F, theta, norm = sumrate_step(env, actor, opt)
    assert rate.shape == (12,) and theta[0].shape == (3, 8) and float(norm) > 0
    grads = [p.grad for p in actor.parameters() if p.requires_grad]
    assert any(g is not None and bool((g != 0).any()) for g in grads)
    base = unwrap(env)  # the loss is minus the mean band rate (S rows per channel)
    rows = [tie_phases(t, 4) for t in theta]
    torch.testing.assert_close(-loss, band_rate(base.channels(), rows, F)[0].mean(), rtol=1e-5, atol=0)


def test_wideband_pool_env_serves_each_realisation_s_rows():
    sc = ScenarioConfig(num_hops=1, users=2, antennas=4, ris_elements=8, **WIDE)
    pool = sample_channels(sc, 3, generator=make_generator(0))
    cfg = env_cfg(hops=1, users=2, antennas=4, n=8, num_envs=3, kind="geometric", scenario=WIDE,
                  action_mode="phases", normalization="none")
    env = make_env(cfg, channels=pool)
    env.reset()
    got = unwrap(env).channels()
    assert torch.equal(got.H[0], pool.H[0]) and torch.equal(got.w, pool.w)


def test_wideband_schemes_and_random_search():
    sc = ScenarioConfig(num_hops=1, users=2, antennas=4, ris_elements=8, **WIDE)
    band, centre = wideband_heldout(sc, 2, 0, "cpu")
    rows = run_wideband_schemes(band, centre, ["zf_wf", "wb_center", "random"], power=10.0, bandwidth_hz=12e9,
                                solver_options={"ao": {"restarts": 1, "max_iters": 3}, "random": {"tries": 4}})
    rates = {r["scheme"]: r["sum_rate"] for r in rows if r["channel"] == 0}
    assert rates["wb_center"] > rates["zf_wf"] > 0 and rates["random"] > 0
    # one random profile = the band rate of that profile with ZF-WF per subcarrier (the numpy twin)
    rs, _ = wideband_random_search(band, 1, power=10.0, seed=3)
    want = numpy_zf_wf_band_rate(band, band_phases(random_profile(band, 3), band), 10.0)
    np.testing.assert_allclose(rs.numpy(), want, rtol=1e-4)
    with pytest.raises(ValueError, match="no wideband meaning"):
        run_wideband_schemes(band, centre, ["ao"], power=10.0, bandwidth_hz=12e9)


def _compose(name: str, overrides):
    return compose_cached(name, overrides)


def test_train_and_evaluate_configs_accept_wideband_and_refuse_the_rest(caplog):
    small = ["hop=1", "subcarriers=4", "budget=smoke"]
    eff = effective_config(_compose("train", small + ["agent=sumrate", "network=gnn",
                                                      "eval_schemes=[zf_wf,wb_center,wb_ttd]"]))
    assert eff.scenario.subcarriers == 4 and eff.env.action_mode == "phases"
    ddpg = _compose("train", small + ["agent=ddpg"])
    with caplog.at_level("WARNING", logger="ris_thz.config"):
        assert effective_config(ddpg).env.action_mode == "phases"
    assert "eval_schemes: ['zf_no_ris'" in caplog.text and "are skipped" in caplog.text  # the default list
    variants = [(_compose("train", small + ["agent=ddpg_paper"]), "env.action_mode")]
    for key, value, name in (("init", "method2", "env.init"), ("csi_nmse", 0.01, "csi_nmse")):
        cfg = ddpg.copy()
        cfg[key] = value
        variants.append((cfg, name))
    for cfg, key in variants:
        with pytest.raises(ValueError, match=f"^{key}: .*wideband") as err:
            effective_config(cfg)
        assert "\n" not in str(err.value)
    ev = _compose("evaluate", ["hop=1", "subcarriers=4", "schemes=[zf_wf,wb_center,wb_wideband,wb_ttd,random,policy]",
                               "+solver_options.random.tries=5"])
    validate_evaluate_config(ev, ("ddpg", "policy"))
    ev.schemes, ev.solver_options = ["ao", "zf_wf"], {}
    with pytest.raises(ValueError, match=r"^schemes: \['ao'\] have no wideband meaning"):
        validate_evaluate_config(ev, ("ddpg", "policy"))


def test_policy_env_on_a_wideband_set_has_one_env_per_realisation():
    """Evaluation of a trained policy on a wideband held-out set: B envs for B realisations (B S rows)."""
    from ris_thz.training.policy import policy_env

    cfg = effective_config(_compose("train", ["hop=1", "subcarriers=4", "budget=smoke", "agent=sumrate",
                                              "network=gnn", "users=2", "antennas=4", "ris_elements=8",
                                              "eval_schemes=[zf_wf]"]))
    band, _ = wideband_heldout(cfg.scenario, 3, 0, "cpu")
    env = policy_env(cfg, band, steps=1, device="cpu", stats=None)
    td = env.reset()
    assert env.batch_size == (3,) and td["sum_rate"].shape == (3,)
    assert torch.equal(unwrap(env).channels().w, band.w)
