"""Equivariant learned beamformer (ris_thz.agents.gnn): permutation equivariance, any K, a short training run."""

from __future__ import annotations

import pytest
import torch

from ris_thz.agents.exact import feasible_sum_rate, sumrate_update
from ris_thz.agents.gnn import GNNConfig, make_gnn_actor
from ris_thz.beamforming import solve
from ris_thz.channel import make_generator, sample_channels
from ris_thz.envs import make_env

from envcfg import env_cfg


def make_cfg(*, hops=1, users=4, antennas=4, n=8, num_envs=5, seed=0, kind="iid", scenario=None, **env):
    env.setdefault("normalization", "none")
    env.setdefault("keep_state", True)
    return env_cfg(hops=hops, users=users, antennas=antennas, n=n, num_envs=num_envs, seed=seed, kind=kind,
                   scenario=scenario, **env)


def _permute_users(td, perm):
    td = td.clone()
    for key in ("g", "w"):
        td.set(("channels", key), td.get(("channels", key))[:, perm].clone())
    return td


def _split(env, action):
    """(F [B, M, K] or None, [theta_i]) decoded in the env's layout."""
    return env.base_env.decode_action(action)


@pytest.mark.parametrize("mode", ["phases", "full"])
@pytest.mark.parametrize("hops", [1, 2])
@pytest.mark.parametrize("head,refine,chains,rates", [("both", 0, 0, False), ("linear", 0, 0, False), ("beam", 2, 0, False), ("both", 2, 2, False), ("both", 2, 2, True)])
def test_permuting_users_permutes_the_outputs(mode, hops, head, refine, chains, rates):
    torch.manual_seed(0)
    env = make_env(make_cfg(hops=hops, action_mode=mode, layout="interleaved" if hops == 2 else "blocks"))
    actor = make_gnn_actor(env, dict(hidden=32, layers=2, phase_head=head, refine_steps=refine,
                                        user_chains=chains, chain_rates=rates))
    td = env.reset()
    actor.train()
    actor(td.clone())  # fits the input scales
    actor.eval()
    perm = torch.tensor([2, 0, 3, 1])
    a = actor(td.clone()).get("action")
    b = actor(_permute_users(td, perm)).get("action")
    Fa, ta = _split(env, a)
    Fb, tb = _split(env, b)
    # chain_rates: the sharp selection (beta 10 on log rates) amplifies float32 round-off of the permuted sums
    # to ~1e-4; a real equivariance error is O(1)
    tol = dict(rtol=1e-3, atol=1e-3) if rates else dict(rtol=1e-4, atol=1e-5)
    for x, y in zip(ta, tb):
        torch.testing.assert_close(x, y, **tol)  # phases invariant
    if mode == "full":
        torch.testing.assert_close(Fb, Fa[..., perm], **tol)  # F columns permuted
    # and the output really depends on the channel (not a constant)
    other = env.reset()
    assert not torch.allclose(actor(other.clone()).get("action"), a)


def test_a_policy_built_at_k4_runs_at_k6():
    torch.manual_seed(0)
    env4 = make_env(make_cfg(users=4, antennas=8, action_mode="full"))
    actor = make_gnn_actor(env4, GNNConfig(hidden=32, refine_steps=1))
    actor(env4.reset())
    env6 = make_env(make_cfg(users=6, antennas=8, action_mode="full", num_envs=3))
    td = actor(env6.reset())
    assert td.get("action").shape == (3, env6.base_env.action_dim)
    rate = feasible_sum_rate(env6.base_env, td.get("action"))
    assert torch.isfinite(rate).all() and (rate > 0).all()


def test_mlp_baseline_and_config_errors():
    env = make_env(make_cfg(action_mode="phases"))
    td = make_gnn_actor(env, dict(arch="mlp", hidden=16))(env.reset())
    assert td.get("action").shape == (5, env.base_env.action_dim)
    with pytest.raises(ValueError, match="unknown key"):
        make_gnn_actor(env, dict(width=3))
    with pytest.raises(ValueError, match="phase_head"):
        make_gnn_actor(env, dict(phase_head="nope"))
    with pytest.raises(ValueError, match="user_chains"):
        make_gnn_actor(env, dict(user_chains=2))


def test_input_scales_are_state():
    env = make_env(make_cfg(action_mode="phases", kind="geometric",
                            scenario=dict(name="paper_aperture", element_model="aperture", direct_blockage_db=40.0)))
    actor = make_gnn_actor(env, dict(hidden=16))
    actor.train()
    actor(env.reset())
    sd = actor.state_dict()
    key = next(k for k in sd if k.endswith("features.scale"))
    assert torch.isfinite(sd[key]).all() and not torch.allclose(sd[key], torch.ones_like(sd[key]))
    assert bool(sd[next(k for k in sd if k.endswith("features.fitted"))])
    clone = make_gnn_actor(env, dict(hidden=16))
    clone.load_state_dict(sd)
    clone.eval(), actor.eval()
    td = env.reset()
    torch.testing.assert_close(clone(td.clone()).get("action"), actor(td.clone()).get("action"))


def test_short_training_beats_closed_form_theta_one_on_heldout():
    """Seeded: 60 sumrate_update steps on a small paper_aperture problem beat ZF-WF and RZF at theta = 1 on
    held-out channels (the learned phases focus the RIS; an untrained or broken gradient path does not)."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # small ops: threads only add contention on a shared machine
    try:
        _short_training(steps=60)
    finally:
        torch.set_num_threads(threads)


def _short_training(steps):
    torch.manual_seed(0)
    cfg = make_cfg(hops=1, users=2, antennas=4, n=16, num_envs=64, kind="geometric", action_mode="phases",
                   phases_precoder="rzf",
                   scenario=dict(name="paper_aperture", element_model="aperture", direct_blockage_db=40.0,
                                 distance_m=10.0))
    env = make_env(cfg)
    actor = make_gnn_actor(env, dict(hidden=64, layers=2))
    opt = torch.optim.Adam(actor.parameters(), lr=2e-3)
    for _ in range(steps):
        sumrate_update(env, actor, opt, grad_clip=1.0, precoder="wmmse2")
    from ris_thz.channel.config import as_scenario_config

    sc = as_scenario_config(cfg.scenario)
    held = sample_channels(sc, 64, generator=make_generator(1234))
    eval_env = make_env(cfg, batch_size=64, channels=held)
    td = eval_env.reset()
    actor.eval()
    with torch.no_grad():
        learned = feasible_sum_rate(eval_env.base_env, actor(td).get("action"), "wmmse2").mean()
        n = eval_env.base_env.Ns[0]
        ones = torch.cat([torch.ones(64, n), torch.zeros(64, n)], -1)  # theta = 1 in the 'blocks' layout
        same_precoder = feasible_sum_rate(eval_env.base_env, ones, "wmmse2").mean()  # isolates the phases
    power = eval_env.base_env.power
    zf = solve("zf_wf", held, power=power).sum_rate.mean()
    rz = solve("rzf", held, power=power).sum_rate.mean()
    rand = solve("random", held, power=power, precoder="rzf", seed=0).sum_rate.mean()
    print(f"learned {learned:.3f}  zf_wf {zf:.3f}  rzf {rz:.3f}  random+rzf {rand:.3f}  wmmse2 theta=1 "
          f"{same_precoder:.3f}")
    assert learned > 1.2 * max(zf, rz, rand, same_precoder), (learned, zf, rz, rand, same_precoder)


def test_chain_rates_need_user_chains():
    env = make_env(make_cfg())
    with pytest.raises(ValueError, match="chain_rates"):
        make_gnn_actor(env, dict(hidden=8, refine_steps=1, user_chains=0, chain_rates=True))
