"""The ``iid`` scenario's ``direct_link`` switch and the ``+experiment=huang2020`` preset (Huang et al. 2020:
single RIS, M = N = K = 4, i.i.d. CN(0, 1) H and g, no direct BS-user link, snr_db = P / sigma^2)."""

from __future__ import annotations

import json

import pytest
import torch
from hydra import compose, initialize_config_dir

from hydra_cache import compose_cached
from ris_thz.beamforming import solve
from ris_thz.channel import (ScenarioConfig, as_scenario_config, complex_normal, make_generator, sample_channels,
                             tx_power_w, validate_scenario)
from ris_thz.config import CONF_DIR, effective_config
from ris_thz.envs import make_env
from ris_thz.system import cascaded_channel
from ris_thz.training import run

torch.set_num_threads(1)

SIZES = dict(kind="iid", num_hops=1, users=4, antennas=4, ris_elements=4)


def _compose(config: str, *overrides: str):
    return compose_cached(config, ["+experiment=huang2020", *overrides])


# ---- the scenario option ---------------------------------------------------------------------------------
def test_no_direct_link_zeroes_w_and_keeps_unit_variance_h_g():
    cfg = ScenarioConfig(**SIZES, direct_link=False)
    gen = make_generator(3)
    ch = sample_channels(cfg, 20000, generator=gen)
    assert ch.w.shape == (20000, 4, 4) and ch.w.dtype == torch.complex64
    assert torch.equal(ch.w, torch.zeros_like(ch.w))  # exactly zero, not small
    for link in (ch.H[0], ch.g):
        power = link.abs().square()
        assert float(power.mean()) == pytest.approx(1.0, rel=0.02)  # CN(0, 1): E|x|^2 = 1
        assert abs(float(link.mean().real)) < 0.01 and abs(float(link.mean().imag)) < 0.01
        assert float(link.real.var()) == pytest.approx(0.5, rel=0.03)  # Re, Im ~ N(0, 1/2) each
    assert ch.noise_power == 1.0 and tx_power_w(cfg) == pytest.approx(1000.0)
    # the RIS links are the same draws as with the direct link, and the stream ends in the same state
    gen_on = make_generator(3)
    on = sample_channels(ScenarioConfig(**SIZES), 20000, generator=gen_on)
    assert torch.equal(on.H[0], ch.H[0]) and torch.equal(on.g, ch.g) and not torch.equal(on.w, ch.w)
    assert torch.equal(gen.get_state(), gen_on.get_state())


def test_default_draws_unchanged():
    """direct_link defaults to true and the iid draws are those of before the option (H, then g, then w from
    one CN(0, 1) stream), pinned to values recorded before the change."""
    assert ScenarioConfig().direct_link is True
    ch = sample_channels(ScenarioConfig(**SIZES), 3, generator=make_generator(123))
    gen = make_generator(123)
    expected = [complex_normal((3, 4, 4), gen) for _ in range(3)]  # H [B, N, M], g [B, K, N], w [B, K, M]
    for got, want in zip((ch.H[0], ch.g, ch.w), expected):
        assert torch.equal(got, want)
    assert complex(ch.H[0][0, 0, 0]) == pytest.approx(0.23855674 - 0.12570748j, abs=1e-7)
    assert complex(ch.w[0, 0, 0]) == pytest.approx(-0.69274294 - 1.49385440j, abs=1e-7)
    sums = [float(t.abs().sum()) for t in (ch.H[0], ch.g, ch.w)]
    assert sums == pytest.approx([42.66753005981445, 44.52168655395508, 39.36513900756836], rel=1e-6)


def test_direct_link_false_is_iid_only():
    validate_scenario(ScenarioConfig(**SIZES, direct_link=False))
    with pytest.raises(ValueError, match="direct_link"):
        validate_scenario(ScenarioConfig(num_hops=1, direct_link=False))  # geometric: blockage_probability=1


# ---- the preset ------------------------------------------------------------------------------------------
def test_preset_composes_for_train_and_evaluate():
    cfg = effective_config(_compose("train", "agent=ddpg_paper", "budget=smoke"))
    sc = as_scenario_config(cfg.scenario)
    assert (sc.name, sc.kind, sc.num_hops, sc.users, sc.antennas, sc.ris_elements) == ("huang2020", "iid", 1, 4, 4, 4)
    assert sc.direct_link is False and sc.snr_db == 30.0 and tx_power_w(sc) == pytest.approx(1000.0)
    assert cfg.env.action_mode == "full"  # ddpg_paper: F and Phi from the actor
    sc2 = as_scenario_config(_compose("train", "scenario.snr_db=20").scenario)
    assert tx_power_w(sc2) == pytest.approx(100.0) and sc2.direct_link is False
    ev = as_scenario_config(_compose("evaluate", "num_channels=4").scenario)
    assert ev.direct_link is False and ev.users == ev.antennas == ev.ris_elements == 4 and ev.num_hops == 1
    # the env built from the preset serves w = 0 and the composite channel is the RIS path alone
    env = make_env(effective_config(_compose("train", "env.norm_samples=32", "num_envs=4")), batch_size=4)
    env.reset()
    ch = env.base_env.channels()
    assert torch.equal(ch.w, torch.zeros_like(ch.w))
    theta = [torch.exp(1j * torch.rand(4, 4)).to(ch.H[0].dtype)]
    assert torch.allclose(cascaded_channel(ch.H, ch.g, ch.w, theta), ch.g @ (theta[0][..., None] * ch.H[0]))


def test_solvers_on_the_preset():
    sc = as_scenario_config(_compose("train").scenario)
    ch = sample_channels(sc, 4, generator=make_generator(0))
    power = tx_power_w(sc)
    rates = {name: solve(name, ch, power=power, generator=make_generator(1)).sum_rate for name in ("zf_wf", "ao")}
    for name, rate in rates.items():
        assert rate.shape == (4,) and bool(torch.isfinite(rate).all()) and bool((rate > 0).all()), name
    # AO's theta = 1 floor makes ao >= zf_wf hold by construction; what can fail: N = 4 elements buy a real gain
    # on average (measured +5.4 bit/s/Hz over these 4 channels at 30 dB), and the rate is the SINR formula's for
    # the returned (F, theta)
    assert float((rates["ao"] - rates["zf_wf"]).mean()) > 2.0
    bf = solve("ao", ch, power=power, generator=make_generator(1))
    h = ch.g @ (bf.phases[0][..., None] * ch.H[0])  # w = 0: the RIS path alone
    G = (h @ bf.F).abs().square().double()
    sig = torch.diagonal(G, dim1=-2, dim2=-1)
    torch.testing.assert_close(bf.sum_rate.double(), torch.log2(1 + sig / (G.sum(-1) - sig + 1.0)).sum(-1),
                               rtol=1e-5, atol=0)
    with pytest.raises(ValueError, match="direct"):  # no RIS and no direct link: nothing to zero-force
        solve("zf_no_ris", ch, power=power)


def test_smoke_training_run(tmp_path):
    cfg = _compose("train", "agent=ddpg_paper", "budget=smoke", "budget.num_threads=1", "network=small",
                   "network.actor_hidden=[32,32]", "network.critic_hidden=[32,32]", "env.norm_samples=64",
                   "eval_schemes=[zf_no_ris,zf_wf,ao]")
    summary = run(cfg, tmp_path, progress=False)
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["label"] == "ddpg_heldout" and {"zf_wf", "ao", "ddpg_heldout"} <= set(on_disk["schemes"])
    assert "zf_no_ris" in on_disk["skipped_schemes"]  # w = 0: the RIS-less benchmark has nothing to serve
    assert summary["schemes"]["ddpg_heldout"]["mean_sum_rate"] > 0
    assert summary["train"]["env_steps"] == 40
