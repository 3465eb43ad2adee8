"""RISEnv + transforms: specs, feasibility, reward, transforms, seeding, collectors, errors."""

from __future__ import annotations

import pytest
import torch
from omegaconf import OmegaConf
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from ris_thz.channel import sample_iid_channels
from ris_thz.envs import ComplexSplit, EnvConfig, make_base_env, make_env
from ris_thz.envs.transforms import FlatObservation, build_transforms, feature_keys

from envcfg import env_cfg


def make_cfg(*, hops=2, users=2, antennas=4, n=4, num_envs=4, seed=0, kind="iid", **env):
    env.setdefault("episode_steps", 5)
    env.setdefault("norm_samples", 64)
    return env_cfg(hops=hops, users=users, antennas=antennas, n=n, num_envs=num_envs, seed=seed, kind=kind, **env)


def _blocks_decode(a, shapes):
    """Independent decoder of the documented 'blocks' layout: per block [Re(vec), Im(vec)]."""
    out, off = [], 0
    for shape in shapes:
        n = 1
        for s in shape:
            n *= s
        re, im = a[..., off:off + n], a[..., off + n:off + 2 * n]
        out.append(torch.complex(re, im).reshape(*a.shape[:-1], *shape))
        off += 2 * n
    return out


@pytest.mark.parametrize("hops", [0, 1, 2, 3])
@pytest.mark.parametrize("users,antennas", [(2, 4), (6, 4)])
@pytest.mark.parametrize("B", [1, 64])
def test_check_env_specs(hops, users, antennas, B):
    env = make_env(make_cfg(hops=hops, users=users, antennas=antennas, num_envs=B))
    check_env_specs(env)
    M, K, N = antennas, users, 4
    assert env.action_spec.shape == (B, 2 * M * K + 2 * N * hops)
    d_s = 2 * M * K + 2 * N * hops + (2 * M * N + 2 * N * N * (hops - 1) + 2 * K * N if hops else 0) + 2 * K * M
    assert env.observation_spec["observation"].shape == (B, d_s)
    assert env.observation_spec["observation"].dtype == torch.float32


@pytest.mark.parametrize("mode,obs,norm", [("phases", "full", "vecnorm"), ("full", "cascaded", "none"),
                                           ("phases", "cascaded", "observation_norm")])
def test_check_env_specs_variants(mode, obs, norm):
    env = make_env(make_cfg(hops=2, users=2, antennas=4, action_mode=mode, observation=obs, normalization=norm,
                            phases_precoder="rzf", channel_process="gauss_markov", correlation=0.9))
    check_env_specs(env)
    assert env.action_spec.shape[-1] == (0 if mode == "phases" else 16) + 16


def test_projection_of_arbitrary_actions_is_feasible():
    cfg = make_cfg(hops=2, users=3, antennas=4, n=5, num_envs=8, keep_state=True)
    env = make_env(cfg)
    power = env.base_env.power
    td = env.reset()
    gen = torch.Generator().manual_seed(3)
    for scale in (1e-6, 1.0, 1e4):
        a = scale * torch.randn(env.action_spec.shape, generator=gen)
        a[0] = 0.0  # all-zero action: documented guard (equal-power F, theta = 1)
        td = env.step(td.set("action", a))["next"]
        F = torch.view_as_complex(td["prev_action", "F"])
        assert torch.allclose(F.abs().square().sum((-2, -1)), torch.full((8,), power), rtol=1e-5)
        for i in (1, 2):
            theta = torch.view_as_complex(td["prev_action", f"theta_{i}"])
            assert torch.allclose(theta.abs(), torch.ones_like(theta.abs()), atol=1e-6)
        # projection is per element, not an L1-style rescaling: the phase of each raw theta is kept
        raw = _blocks_decode(a[1:], [(4, 3), (5,), (5,)])[1]
        theta1 = torch.view_as_complex(td["prev_action", "theta_1"])[1:]
        assert torch.allclose(theta1, raw / raw.abs(), atol=1e-5)


def _sum_rate_independent(td, a, M, K, Ns, power):
    """SINR/rates from scratch (einsum, no ris_thz.system), on the channels in the tensordict."""
    c = lambda k: torch.view_as_complex(td["channels", k].double().contiguous())  # noqa: E731
    F, *th = _blocks_decode(a, [(M, K)] + [(n,) for n in Ns])
    F = F * (power / F.abs().square().sum((-2, -1), keepdim=True)).sqrt()
    th = [t / t.abs() for t in th]
    h = c("w").clone()
    if Ns:
        x = c("g")
        for i in range(len(Ns), 0, -1):
            x = torch.einsum("bkn,bn,bnm->bkm", x, th[i - 1], c(f"H_{i}"))
        h = h + x
    G = torch.einsum("bkm,bmj->bkj", h, F).abs().square()
    sig = torch.diagonal(G, dim1=-2, dim2=-1)
    sinr = sig / (G.sum(-1) - sig + td["channels", "noise_power"].double().unsqueeze(-1))
    return torch.log2(1 + sinr).sum(-1)


@pytest.mark.parametrize("hops", [0, 1, 3])
def test_reward_equals_independent_sum_rate(hops):
    M, K, N = 4, 3, 5
    base = make_base_env(make_cfg(hops=hops, users=K, antennas=M, n=N).scenario,
                         EnvConfig(episode_steps=4), batch_size=16, seed=1)
    td = base.reset()
    gen = torch.Generator().manual_seed(0)
    for _ in range(3):
        a = torch.randn(base.action_spec.shape, generator=gen)
        expected = _sum_rate_independent(td, a.double(), M, K, [N] * hops, base.power).float()
        out = base.step(td.set("action", a))["next"]
        assert torch.allclose(out["reward"].squeeze(-1), expected, rtol=1e-4, atol=1e-5)
        assert torch.allclose(out["sum_rate"], out["user_rates"].sum(-1), rtol=1e-6)
        assert torch.allclose(out["throughput"], out["sum_rate"] * 12e9, rtol=1e-6)
        td = out


def test_penalty_and_truncation():
    cfg = make_cfg(reward_penalty=0.5, episode_steps=3, keep_state=True)
    env = make_env(cfg)
    td = env.rollout(3, break_when_any_done=False)
    nxt = td["next"]
    assert torch.allclose(nxt["reward"].squeeze(-1), nxt["sum_rate"] - 0.5 * nxt["direction_change"], atol=1e-5)
    assert (nxt["direction_change"] > 0).all()
    assert not nxt["truncated"][:, :2].any() and nxt["truncated"][:, 2].all()
    assert torch.equal(nxt["done"], nxt["truncated"]) and not nxt["terminated"].any()


@pytest.mark.parametrize("layout", ["blocks", "interleaved"])
def test_complex_split_is_invertible(layout):
    base = make_base_env(make_cfg(hops=2, users=3, antennas=4, n=5).scenario, EnvConfig(), batch_size=6)
    td = base.reset()
    keys = feature_keys(base)
    split = ComplexSplit(keys, layout=layout, dtype=torch.float32)
    split.transform_observation_spec(base.observation_spec.clone())
    out = split(td.clone(False))
    assert out["features", "channels", "H_2"].shape == (6, 2 * 5 * 5)
    if layout == "blocks":  # [Re(vec), Im(vec)]
        H2 = torch.view_as_complex(td["channels", "H_2"])
        assert torch.equal(out["features", "channels", "H_2"][:, :25], H2.real.reshape(6, 25))
        assert torch.equal(out["features", "channels", "H_2"][:, 25:], H2.imag.reshape(6, 25))
    back = split.inv(TensorDict({k: out[k] for k in split.out_keys}, batch_size=[6]))
    for k in keys:
        assert torch.equal(back[k], td[k])
    assert torch.equal(split.to_complex(out, ("channels", "g")), torch.view_as_complex(td["channels", "g"]))


def test_fused_observation_equals_reference_stack():
    cfg = make_cfg(hops=2, users=3, antennas=4, n=5, num_envs=8)
    fused = make_env(cfg)
    cfg.env.fused_features = False
    ref = make_env(cfg, stats=fused.norm_stats)
    assert isinstance(fused.transform[0], FlatObservation)
    gen = torch.Generator().manual_seed(0)
    a_list = [torch.randn(fused.action_spec.shape, generator=gen) for _ in range(7)]
    for env in (fused, ref):
        env.set_seed(5)
    tf, tr = fused.reset(), ref.reset()
    for a in a_list:  # crosses a reset (T = 5) through step_and_maybe_reset
        assert torch.allclose(tf["observation"], tr["observation"], atol=1e-4, rtol=1e-5)
        _, tf = fused.step_and_maybe_reset(tf.set("action", a))
        _, tr = ref.step_and_maybe_reset(tr.set("action", a))
    assert set(tf.keys()) == set(tr.keys())


def test_whitened_observation_is_standard_on_fresh_channels():
    cfg = make_cfg(hops=2, users=2, antennas=4, n=4, num_envs=4096, norm_samples=4096, seed=0)
    env = make_env(cfg)
    env.set_seed(12345)  # fresh channels, not the statistics' stream
    obs = env.reset()["observation"]
    mean, std = obs.mean(0), obs.std(0)
    assert mean.abs().max() < 0.12 and std.sub(1).abs().max() < 0.12
    # without whitening the scales differ by orders of magnitude (power P = 1000 in F)
    cfg.env.normalization = "none"
    raw = make_env(cfg).reset()["observation"]
    assert raw.std(0).max() / raw.std(0).min() > 10


def test_norm_stats_file_roundtrip(tmp_path):
    path = str(tmp_path / "stats.pt")
    cfg = make_cfg(norm_stats_path=path)
    a = make_env(cfg)
    cfg.env.norm_seed = 999  # ignored: the file wins
    b = make_env(cfg)
    assert torch.equal(a.norm_stats["loc"], b.norm_stats["loc"])
    assert torch.equal(a.norm_stats["scale"], b.norm_stats["scale"])


def _run(env, seed, steps=6):
    env.set_seed(seed)
    gen = torch.Generator().manual_seed(42)
    td = env.reset()
    obs, rew = [td["observation"]], []
    for _ in range(steps):
        td = env.step(td.set("action", torch.randn(env.action_spec.shape, generator=gen)))
        rew.append(td["next", "reward"])
        obs.append(td["next", "observation"])
        td = td["next"]
    return torch.stack(obs), torch.stack(rew)


@pytest.mark.parametrize("kind,process", [("iid", "static"), ("iid", "gauss_markov"), ("geometric", "static")])
def test_seeds_reproduce_rollouts(kind, process):
    env = make_env(make_cfg(kind=kind, channel_process=process, episode_steps=4))
    o1, r1 = _run(env, 7)
    o2, r2 = _run(make_env(make_cfg(kind=kind, channel_process=process, episode_steps=4)), 7)
    o3, r3 = _run(env, 8)
    assert torch.equal(o1, o2) and torch.equal(r1, r2)
    assert not torch.allclose(r1, r3)


def test_partial_reset_only_touches_selected_envs():
    env = make_env(make_cfg(num_envs=4, keep_state=True))
    td = env.reset()
    td = env.step(td.set("action", env.action_spec.rand()))["next"]
    H_before = td["channels", "H_1"].clone()
    reset = torch.tensor([[True], [False], [False], [True]])
    out = env.reset(td.clone().set("_reset", reset))
    H_after = out["channels", "H_1"]
    assert torch.equal(H_after[1:3], H_before[1:3])
    assert not torch.allclose(H_after[0], H_before[0]) and not torch.allclose(H_after[3], H_before[3])
    assert torch.equal(env.base_env._t, torch.tensor([0, 1, 1, 0]))
    assert torch.equal(out["prev_action", "F"][1:3], td["prev_action", "F"][1:3])


def test_gauss_markov_correlation():
    cfg = make_cfg(num_envs=256, channel_process="gauss_markov", correlation=0.8, keep_state=True,
                   normalization="none")
    env = make_env(cfg)
    td = env.reset()
    H0 = torch.view_as_complex(td["channels", "H_1"].clone())
    td = env.step(td.set("action", env.action_spec.rand()))["next"]
    H1 = torch.view_as_complex(td["channels", "H_1"])
    corr = (H1 * H0.conj()).mean().real / H0.abs().square().mean()
    assert abs(corr - 0.8) < 0.05 and abs(H1.abs().square().mean() - 1) < 0.05
    cfg.env.correlation = 1.0
    env = make_env(cfg)
    td = env.reset()
    H0 = td["channels", "H_1"].clone()
    assert torch.equal(env.step(td.set("action", env.action_spec.rand()))["next", "channels", "H_1"], H0)


def test_online_pool_serves_given_channels():
    pool = sample_iid_channels(6, antennas=4, users=2, ris_elements=[4, 4], generator=torch.Generator().manual_seed(1))
    cfg = make_cfg(num_envs=3, keep_state=True)
    env = make_env(cfg, channels=pool)
    for cycle in range(3):  # env b serves pool[b], pool[b + 3], pool[b], ...
        td = env.reset()
        idx = torch.arange(3) + 3 * (cycle % 2)
        assert torch.equal(torch.view_as_complex(td["channels", "H_2"]), pool.H[1][idx])
        assert torch.equal(torch.view_as_complex(td["channels", "w"]), pool.w[idx])
    env.set_seed(0)  # rewinds the pool
    assert torch.equal(torch.view_as_complex(env.reset()["channels", "g"]), pool.g[:3])


@pytest.mark.parametrize("init", ["method1", "method2"])
def test_init_methods(init):
    cfg = make_cfg(num_envs=8, users=3, antennas=4, init=init, keep_state=True)
    base = make_env(cfg).base_env
    td = base.reset()
    F = torch.view_as_complex(td["prev_action", "F"])
    assert torch.allclose(F.abs().square().sum((-2, -1)), torch.full((8,), base.power), rtol=1e-4)
    if init == "method1":  # zero forcing: no inter-user interference
        from ris_thz.system import cascaded_channel, received_gains
        ch = base.channels()
        h = cascaded_channel(ch.H, ch.g, ch.w, base._theta)
        G = received_gains(h, F)
        off = G - torch.diag_embed(torch.diagonal(G, dim1=-2, dim2=-1))
        assert off.max() < 1e-6 * G.max()


def test_collector():
    from torchrl.collectors import Collector
    from torchrl.envs.utils import RandomPolicy

    cfg = make_cfg(num_envs=4, episode_steps=3)
    env = make_env(cfg)
    collector = Collector(lambda: make_env(cfg), RandomPolicy(env.action_spec), frames_per_batch=24, total_frames=48)
    batches = list(collector)
    collector.shutdown()
    assert len(batches) == 2
    b = batches[0]
    assert b["next", "observation"].shape[-1] == env.observation_spec["observation"].shape[-1]
    assert b.numel() == 24 and b["next", "truncated"].any()


def test_bad_inputs_raise_clear_errors():
    env = make_env(make_cfg(num_envs=2))
    td = env.reset()
    a = env.action_spec.rand()
    a[0, 3] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        env.step(td.clone().set("action", a))
    for bad in (float("inf"), -float("inf")):  # the check reduces to min / max: both signs of inf are caught
        a = env.action_spec.rand()
        a[1, -1] = bad
        with pytest.raises(ValueError, match="NaN or inf"):
            env.step(td.clone().set("action", a))
    with pytest.raises(ValueError, match=r"expected shape \[2, 32\]"):
        env.base_env._step(td.clone().set("action", torch.zeros(2, 31)))
    with pytest.raises(ValueError, match=r"env\.init.*users"):
        make_env(make_cfg(users=6, antennas=4, init="method1"))
    with pytest.raises(ValueError, match=r"env\.phases_precoder=zf_wf.*users"):
        make_env(make_cfg(users=6, antennas=4, action_mode="phases", phases_precoder="zf_wf"))
    # auto picks a precoder that works for K > M, and a full action when nothing asks for phases
    assert make_env(make_cfg(users=6, antennas=4, action_mode="phases")).base_env.cfg.phases_precoder == "rzf"
    assert make_env(make_cfg()).base_env.cfg.action_mode == "full"
    with pytest.raises(ValueError, match=r"env\.action_mode=phases.*num_hops"):
        make_env(make_cfg(hops=0, action_mode="phases"))
    with pytest.raises(ValueError, match=r"env\.action_mode"):
        make_env(make_cfg(action_mode="both"))
    with pytest.raises(ValueError, match=r"env\.channel_process=gauss_markov"):
        pool = sample_iid_channels(2, antennas=4, users=2, ris_elements=[4, 4])
        make_env(make_cfg(channel_process="gauss_markov"), channels=pool)
    with pytest.raises(ValueError, match=r"env\.correlation"):
        make_env(make_cfg(correlation=1.5))
    # documented guard when checks are off: non-finite entries become 0, the action stays feasible
    env = make_env(make_cfg(num_envs=2, check_actions=False, keep_state=True))
    out = env.step(env.reset().set("action", a))["next"]
    assert torch.isfinite(out["reward"]).all()


def test_build_transforms_requires_stats():
    base = make_base_env(make_cfg().scenario, EnvConfig(), batch_size=2)
    with pytest.raises(ValueError, match="observation_norm"):
        build_transforms(base, EnvConfig(), None)


def test_default_yaml_matches_schema():
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "conf" / "env" / "default.yaml"
    merged = OmegaConf.merge(OmegaConf.structured(EnvConfig), OmegaConf.load(path))  # rejects unknown keys
    assert OmegaConf.to_object(merged) == EnvConfig()  # the YAML states the dataclass defaults


def test_gauss_markov_is_refused_for_channels_with_a_los_mean():
    # rho X + sqrt(1 - rho^2) X_new would add the fixed LoS part up in phase (channel power grows)
    with pytest.raises(ValueError, match=r"gauss_markov.*kind=iid"):
        make_env(make_cfg(kind="geometric", channel_process="gauss_markov"))
