"""Every bad input is one line ``error: <key>: ...`` with exit code 2, no traceback, and leaves no run dir.

Each row of the table runs in this process (one interpreter start instead of one per row) through the CLI's
own code: rows that Hydra rejects, and every fifth row, through ``main()`` itself (argument parsing, both Hydra
compositions, the run dir Hydra creates); the others through one composition and the app function under
``clean_errors`` (``hydra_main.__wrapped__``: the same validation, message, exit code and run dir cleanup). A
sample also runs as real subprocesses (``python -m ...``).
"""

from __future__ import annotations

import importlib
import json
import sys
import time
from pathlib import Path

import pytest
from cli import (EVALUATE_BASE, TRAIN_BASE, _reset_hydra, assert_one_line_error, cli_composed, cli_inprocess,
                 cli_subprocess)

# (argv after the module, the key the error must name first, a fragment of the message)
TRAIN_BAD = [
    # Hydra's own errors: bad value type, unknown key, unknown group option, unparsable override
    (["users=2.5"], "users", "expected an integer, got '2.5'"),
    (["lr=abc"], "lr", "expected a number, got 'abc'"),
    (["userz=4"], "userz", "did you mean 'users'?"),
    (["scenario.noise_figre_db=1"], "scenario.noise_figre_db", "did you mean 'scenario.noise_figure_db'"),
    (["agent=sumrate", "agent.batch_size=3"], "agent.batch_size", "not a key of the selected agent preset"),
    (["scenario=nope"], "scenario", "no option 'nope'; available: file, iid, paper"),
    (["agent=nope"], "agent", "no option 'nope'; available: ddpg, ddpg_paper, sumrate, td3"),
    (["users=[1,"], "users=[1,", "cannot parse this override"),
    (["hop=${nope}"], "hop", "Interpolation key 'nope' not found"),
    # the paper's short keys
    (["seed=-1"], "seed", "must be an integer in [0, 2**63 - 1], got -1"),
    (["seed=9223372036854775808"], "seed", "2**63 - 1"),
    (["hop=-1"], "hop", "must be an integer >= 0"),
    (["users=0"], "users", "must be an integer >= 1"),
    (["antennas=0"], "antennas", "must be an integer >= 1"),
    (["ris_elements=0"], "ris_elements", "must be an integer >= 1"),
    (["distance=0"], "distance", "must be a finite number > 0"),
    (["distance=nan"], "distance", "got nan"),
    (["tx_power_w=-1"], "tx_power_w", "must be a finite number > 0"),
    (["rician_k=-1"], "rician_k", "must be a number >= 0 (inf allowed)"),
    (["lr=0"], "lr", "must be a finite number > 0"),
    (["lr=inf"], "lr", "got inf"),
    (["lr=nan"], "lr", "got nan"),
    (["device=tpu"], "device", "expected 'cpu', 'cuda' or 'cuda:N'"),
    (["mode=sideways"], "mode", "expected one of ['heldout', 'online']"),
    (["num_envs=0"], "num_envs", "must be null or an integer >= 1"),
    (["eval_schemes=[zf_wf,nope]"], "eval_schemes", "unknown scheme(s) ['nope']"),
    (["objective=best"], "objective", "expected one of ['ratio', 'rate', 'policy_plus_ao'], got 'best'"),
    (["objective=ratio", "eval_schemes=[]"], "objective", "ratio is a ratio to the best classical scheme"),
    (["objective=policy_plus_ao", "budget.eval_polish_iters=0"], "objective",
     "policy_plus_ao needs the AO refinement of the policy's action"),
    (["objective=policy_plus_ao", "budget.eval_polish_solver=rcg"], "objective", "budget.eval_polish_solver='rcg'"),
    # scenario
    (["scenario.noise_figure_db=nan"], "scenario.noise_figure_db", "must be a finite number, got nan"),
    (["scenario.ris_offset_m=nan"], "scenario.ris_offset_m", "must be a finite number, got nan"),
    (["scenario.frequency_hz=-1"], "scenario.frequency_hz", "must be > 0"),
    (["scenario.blockage_probability=1.5"], "scenario.blockage_probability", "in [0, 1]"),
    (["scenario.absorption.relative_humidity=120"], "scenario.absorption.relative_humidity", "in [0, 100]"),
    (["scenario=iid", "scenario.snr_db=inf"], "scenario.snr_db", "must be a finite number, got inf"),
    # budget, logger
    (["budget.max_seconds=-1"], "budget.max_seconds", "null or a number >= 0 (0 = no cap)"),
    (["budget.checkpoint_replay_max_gib=-1"], "budget.checkpoint_replay_max_gib", "0 = never save the replay buffer"),
    (["budget.init_random_frames=-5"], "budget.init_random_frames", "must be an integer >= 0"),
    (["budget.episodes=0"], "budget.episodes", "must be an integer >= 1"),
    (["budget.checkpoint_interval=0"], "budget.checkpoint_interval", "must be an integer >= 1"),
    (["budget.eval_seed_offset=-1"], "budget.eval_seed_offset", "must be an integer in [0, 2**62]"),
    (["logger.log_interval=0"], "logger.log_interval", "must be an integer >= 1"),
    # agent, network, env
    (["agent.min_lr=-1"], "agent.min_lr", "must be a finite number >= 0"),
    (["agent.grad_clip=-1"], "agent.grad_clip", ">= 0 (0 = off)"),
    (["agent=ddpg", "agent.reward_scale=nan"], "agent.reward_scale", "must be a finite number > 0, got nan"),
    (["agent=ddpg", "agent.gamma=1.5"], "agent.gamma", "in [0, 1]"),
    (["agent=ddpg", "agent.tau=0"], "agent.tau", "in (0, 1]"),
    (["agent=ddpg", "agent.buffer_size=8", "agent.batch_size=16"], "agent.batch_size", "<= agent.buffer_size=8"),
    (["agent=td3", "agent.policy_delay=0"], "agent.policy_delay", "must be an integer >= 1"),
    (["agent=sumrate", "agent.lr=-1"], "agent.lr", "must be a finite number > 0"),
    (["network=gnn", "network.hidden=0"], "network.hidden", "must be an integer >= 1"),
    (["agent=ddpg", "network.actor_hidden=[]"], "network.actor_hidden", "a list of at least 1 integer(s) >= 1"),
    (["env.correlation=2"], "env.correlation", "in [0, 1]"),
    (["env.norm_samples=0"], "env.norm_samples", "must be an integer >= 1"),
    (["env.init=method1", "users=9"], "env.init", "needs users <= antennas"),
    # memory, resume, file system
    (["agent=ddpg", "hop=9", "ris_elements=1024"], "agent.buffer_size", "hop=9, ris_elements=1024"),
    (["resume=/nonexistent/run"], "resume", "no such file '/nonexistent/run'"),
    # pre-flight memory (the dominating key and the estimate), values the run would replace silently
    (["agent=sumrate", "num_envs=1000000"], "num_envs", "this training run needs ~"),
    (["agent=ddpg", "num_envs=1000000"], "num_envs", "GiB of memory (RAM + swap) on this machine; lower num_envs"),
    (["subcarriers=100000"], "subcarriers", "this training run needs ~"),
    (["env.episode_steps=0"], "env.episode_steps", "must be an integer >= 1, got 0 (training takes"),
    (["eval_schemes=[zf_wf,zf_wf]"], "eval_schemes", "zf_wf listed more than once"),
    # physical ranges (were "training diverged at step 1", or trained at a meaningless geometry)
    (["tx_power_w=1e308"], "tx_power_w", "must be a finite number <= 1e6 (W; 1e6 W = 90 dBm"),
    (["csi_nmse=1e300"], "csi_nmse", "must be a finite number in [0, 100] (linear NMSE"),
    (["distance=1e-300"], "distance", "must be a finite number >= 1 (m; the users' disk, radius "
     "scenario.user_spread_m=1 m, must lie in front of the BS), got 1e-300"),
    (["scenario.noise_figure_db=1e300"], "scenario.noise_figure_db", "must be a finite number in [-100, 100] (dB"),
    (["scenario.absorption.model=none", "scenario.frequency_hz=1e3"], "scenario.frequency_hz",
     "must be a finite number in [1e9, 1e13] (Hz, 1 GHz .. 10 THz), got 1000.0"),
    (["env.norm_stats_path=/nonexistent/x.pt"], "env.norm_stats_path", "the directory '/nonexistent' does not exist"),
    (["scenario=paper_network", "distance_range=[2,20]"], "distance_range", "has no effect for "
     "scenario.kind=network with user_layout=cell"),
    (["scenario=paper_network", "hop=1"], "hop", "has no effect for kind=network"),
]
EVALUATE_BAD = [
    (["seed=-1"], "seed", "must be an integer in [0, 2**63 - 1], got -1"),
    (["batch_size=0"], "batch_size", "must be an integer >= 1, got 0"),
    (["num_channels=0"], "num_channels", "must be an integer >= 1"),
    (["distances=[1,nan]"], "distances", "finite number > 0"),
    (["schemes=[nope]"], "schemes", "unknown scheme(s) ['nope']; known: align, ao"),
    (["schemes=[]"], "schemes", "give at least one scheme"),
    (["schemes=[ddpg]"], "checkpoint", "needs checkpoint="),
    (["schemes=[ddpg]", "checkpoint=/nonexistent.pt"], "checkpoint", "no such file '/nonexistent.pt'"),
    (["scenario.ris_offset_m=nan"], "scenario.ris_offset_m", "got nan"),
    (["scenario.noise_figure_db=inf"], "scenario.noise_figure_db", "got inf"),
    (["schemes=[ao]", "+solver_options.ao.foo=1"], "solver_options.ao", "unknown option(s) ['foo']"),
    (["users=2.5"], "users", "expected an integer, got '2.5'"),
    (["hop=-1"], "hop", "must be an integer >= 0"),
    (["distance=1e9"], "distance", "the received SNR is -inf dB (< -70 dB"),
    (["distance=1e4"], "distance", "m the received SNR is -9"),
    (["scenario=iid", "scenario.blockage_probability=1.0"], "scenario.blockage_probability",
     "has no effect for kind=iid"),
    (["scenario=iid", "scenario.direct_blockage_db=10"], "scenario.direct_blockage_db", "has no effect for kind=iid"),
    (["scenario.snr_db=10"], "scenario.snr_db", "has no effect for kind=geometric"),
    (["scenario.frequency_hz=5e12", "scenario.absorption.allow_extrapolation=true"], "distance",
     "leave no usable signal"),
    # pre-flight memory (the channel set is generated at once), duplicate schemes
    (["num_channels=100000000"], "num_channels", "this evaluation needs ~"),
    (["subcarriers=100000"], "subcarriers", "this evaluation needs ~"),
    (["schemes=[zf_wf,zf_wf]"], "schemes", "zf_wf listed more than once; give each scheme once"),
    (["schemes=[zf_wf,ddpg,policy]"], "schemes", "ddpg and policy both name the trained policy"),
    # physical ranges (were "a numerical breakdown of the solver", or 0.0 at a meaningless geometry)
    (["tx_power_w=1e308"], "tx_power_w", "must be a finite number <= 1e6"),
    (["csi_nmse=1e300"], "csi_nmse", "must be a finite number in [0, 100]"),
    (["distances=[1e-9]"], "distances", "every distance must be a finite number >= 1 (m; the users' disk"),
    (["scenario=paper_ends", "distances=[0.4]"], "distances", ">= 0.5 (m; the users' disk, radius "
     "scenario.user_spread_m=0.5 m"),
    (["scenario.user_spread_m=0", "distances=[0.05]"], "distances", ">= 0.1 (m; the per-element near-field model"),
    (["scenario.noise_figure_db=-1e300"], "scenario.noise_figure_db", "in [-100, 100]"),
    (["scenario.tx_power_w=1e7"], "scenario.tx_power_w", "must be a finite number <= 1e6"),
    # a RIS network: the chain's keys that it does not read are refused, not silently dropped
    (["scenario=paper_network", "hop=3"], "hop", "has no effect for kind=network (the network has "
     "scenario.network.num_ris RISs"),
    (["scenario=paper_network", "distance=5"], "distance", "has no effect for kind=network (the users are drawn "
     "over the cell"),
    (["scenario=paper_network", "distances=[5,10]"], "distances", "has no effect for scenario.kind=network with "
     "user_layout=cell"),
    (["scenario=paper_network", "scenario.placement=ends"], "scenario.placement",
     "it places the RISs of network.layout=chain only"),
    (["scenario=paper_network", "scenario.ris_tilt_deg=10"], "scenario.ris_tilt_deg",
     "it places the RISs of network.layout=chain only"),
    (["scenario=paper_network", "schemes=[ao]"], "schemes", "'ao' designs a RIS chain"),
]
# the sample that also runs as real subprocesses (one interpreter start each)
SUBPROCESS_SAMPLE = [
    ("ris_thz.train", ["users=2.5"], "users"),
    ("ris_thz.train", ["scenario.noise_figure_db=nan"], "scenario.noise_figure_db"),
    ("ris_thz.evaluate", ["scenario.ris_offset_m=nan"], "scenario.ris_offset_m"),
]


def _cases():
    rows = [("ris_thz.train", TRAIN_BASE, row) for row in TRAIN_BAD]
    rows += [("ris_thz.evaluate", EVALUATE_BASE, row) for row in EVALUATE_BAD]
    for i, (module, base, (args, key, fragment)) in enumerate(rows):
        name = f"{module.split('.')[-1]} {' '.join(args)}"
        yield pytest.param(module, [*base, *args], key, fragment, i % 5 == 0, id=name)


def test_the_table_has_at_least_40_inputs():
    assert len(TRAIN_BAD) + len(EVALUATE_BAD) >= 40


@pytest.mark.parametrize("module,args,key,fragment,full_cli", list(_cases()))
def test_bad_input_is_one_error_line_exit_2_and_no_run_dir(module, args, key, fragment, full_cli, tmp_path):
    hydra_dir, out_dir = tmp_path / "hydra", tmp_path / "out"
    t0 = time.perf_counter()
    result = None if full_cli else cli_composed(module, *args, f"out_dir={out_dir}")
    if result is None:
        result = cli_inprocess(module, *args, f"out_dir={out_dir}", hydra_dir=hydra_dir)
    code, stderr = result
    seconds = time.perf_counter() - t0
    assert_one_line_error(code, stderr, key, fragment)
    assert not hydra_dir.exists() and not out_dir.exists(), "a rejected run left a run dir behind"
    assert seconds < 20, f"{seconds:.1f} s: bad inputs must fail in validation, before any work"


def test_a_file_system_error_is_one_line(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    code, stderr = cli_inprocess("ris_thz.train", *TRAIN_BASE, f"out_dir={blocker / 'run'}",
                                 hydra_dir=tmp_path / "hydra")
    assert_one_line_error(code, stderr, "out_dir", "Not a directory")


def test_suspicious_but_legal_values_warn_and_do_not_fail(caplog):
    from hydra import compose, initialize_config_dir

    from ris_thz.config import CONF_DIR, effective_config

    _reset_hydra()
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose("train", overrides=[*TRAIN_BASE, "scenario.noise_figure_db=-50", "lr=2"])
    with caplog.at_level("WARNING", logger="ris_thz.config"):
        effective_config(cfg)
    text = caplog.text
    assert "scenario.noise_figure_db: -50 dB < 0 dB" in text
    assert "lr: 2 > 1 is an unusually large learning rate" in text


def test_valid_input_passes_validation_unchanged():
    """The validation only rejects: a valid config's effective form is what it was (same seed, same numbers)."""
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from ris_thz.config import CONF_DIR, effective_config, validate_train_config

    _reset_hydra()
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        for overrides in ([], ["agent=td3"], ["agent=sumrate", "network=gnn"], ["agent=ddpg_paper", "hop=0"],
                          ["scenario=iid", "hop=1", "users=4", "antennas=4", "ris_elements=4", "mode=online"],
                          ["scenario.rician_k_h=inf", "budget.max_seconds=0", "env.observation=cascaded"]):
            cfg = compose("train", overrides=[*TRAIN_BASE, *overrides])
            before = OmegaConf.to_container(cfg, resolve=True)
            validate_train_config(cfg)
            assert OmegaConf.to_container(cfg, resolve=True) == before
            effective_config(cfg)


def test_hydra_full_error_keeps_the_full_trace(tmp_path, monkeypatch):
    from hydra.errors import ConfigCompositionException

    monkeypatch.setenv("HYDRA_FULL_ERROR", "1")
    mod = importlib.import_module("ris_thz.train")
    monkeypatch.setattr(sys, "argv", ["ris_thz.train", "users=2.5", f"hydra.run.dir={tmp_path / 'h'}"])
    _reset_hydra()
    try:
        with pytest.raises(ConfigCompositionException):
            mod.main()
    finally:
        _reset_hydra()


@pytest.mark.parametrize("module,args,key", SUBPROCESS_SAMPLE,
                         ids=[f"{m.split('.')[-1]} {' '.join(a)}" for m, a, _ in SUBPROCESS_SAMPLE])
def test_bad_input_through_a_real_subprocess(module, args, key, tmp_path):
    base = TRAIN_BASE if module == "ris_thz.train" else EVALUATE_BASE
    proc = cli_subprocess(module, *base, *args, f"out_dir={tmp_path / 'out'}", tmp=tmp_path)
    assert_one_line_error(proc.returncode, proc.stderr, key)
    assert not (tmp_path / "hydra").exists() and not (tmp_path / "out").exists()


@pytest.mark.parametrize("args,key", [(["userz=4"], "userz"), (["scale=nope"], "scale"), (["scenario=nope"], "scenario"),
                                      (["jobs=-1"], "jobs"), (["jobs=two"], "jobs")])
def test_figures_app_bad_input_is_one_line_exit_2(tmp_path, args, key):
    code, err = cli_inprocess("ris_thz.figures", *args, hydra_dir=tmp_path / "h")
    lines = [l for l in err.splitlines() if l.strip()]
    assert code == 2 and "Traceback" not in err
    assert len([l for l in lines if l.startswith("error:")]) == 1 and key in err


def test_resume_refuses_overrides_and_keeps_the_original_invocation(tmp_path):
    run_dir = tmp_path / "run"
    code, err = cli_inprocess("ris_thz.train", "budget=smoke", "hop=1", "eval_schemes=[zf_wf]", f"out_dir={run_dir}",
                              hydra_dir=tmp_path / "h1")
    assert code == 0, err
    first = json.loads((run_dir / "run_info.json").read_text())
    checkpoint = (run_dir / "checkpoint.pt").read_bytes()
    # a size override on resume would be dropped silently (the run keeps its saved config): refused instead
    code, err = cli_inprocess("ris_thz.train", f"resume={run_dir}", "users=8", hydra_dir=tmp_path / "h2")
    assert code == 2 and "Traceback" not in err
    assert [l for l in err.splitlines() if l.startswith("error:")] == [
        l for l in err.splitlines() if l.startswith("error: resume:") and "users=8" in l]
    assert (run_dir / "checkpoint.pt").read_bytes() == checkpoint  # nothing touched
    code, err = cli_inprocess("ris_thz.train", f"resume={run_dir}", hydra_dir=tmp_path / "h3")
    assert code == 0, err
    info = json.loads((run_dir / "run_info.json").read_text())
    assert info["argv"] == first["argv"]  # the original command line is kept ...
    assert len(info["resumed"]) == 1 and f"resume={run_dir}" in info["resumed"][0]["argv"]  # ... and the resume added


def test_physical_ranges_keep_every_preset_and_figure_valid():
    """The physical bounds refuse no preset: d = 1 .. 20 m (the figures' axis) in every scenario, the edges
    tx_power_w = 1e6 W, csi_nmse = 100, noise figure +-100 dB, 1 GHz .. 10 THz without absorption."""
    from hydra import compose, initialize_config_dir

    from ris_thz.config import CONF_DIR, validate_evaluate_config

    _reset_hydra()
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        for scenario in sorted(p.stem for p in (Path(CONF_DIR) / "scenario").glob("*.yaml")):
            if scenario == "file":  # needs a channel-set file and has no distance (tests/channel/test_io.py)
                continue
            distances = {"iid": "[]", "paper_network": "[]"}.get(scenario, "[1,2,5,10,20]")  # network: cell users,
            # no distance to sweep (distances are refused there)
            validate_evaluate_config(compose("evaluate", overrides=[f"scenario={scenario}", f"distances={distances}"]))
        for overrides in (["tx_power_w=1e6", "csi_nmse=100", "scenario.noise_figure_db=100", "distances=[1]"],
                          ["scenario=paper_ends", "distances=[0.5]", "scenario.noise_figure_db=-100",
                           "scenario.absorption.model=none", "scenario.frequency_hz=1e9"],
                          ["scenario.user_spread_m=0", "distances=[0.1]", "scenario.absorption.model=none",
                           "scenario.frequency_hz=1e13"]):
            validate_evaluate_config(compose("evaluate", overrides=overrides))
    _reset_hydra()


def test_norm_stats_path_in_a_missing_dir_creates_nothing(tmp_path):
    missing = tmp_path / "missing"
    code, stderr = cli_inprocess("ris_thz.train", *TRAIN_BASE, f"env.norm_stats_path={missing / 'x.pt'}",
                                 f"out_dir={tmp_path / 'out'}", hydra_dir=tmp_path / "hydra")
    assert_one_line_error(code, stderr, "env.norm_stats_path", f"the directory '{missing}' does not exist")
    assert not missing.exists() and not (tmp_path / "out").exists()


def _guard_ctx(tmp_path, *, power=10.0, nmse_estimate=False):
    """A minimal training context for the NaN guard: a float32 env with finite channels, no update yet."""
    from types import SimpleNamespace

    import torch
    from omegaconf import OmegaConf

    H = [torch.ones(2, 4, 8, dtype=torch.complex64)]
    g, w = torch.ones(2, 2, 4, dtype=torch.complex64), torch.ones(2, 2, 8, dtype=torch.complex64)
    est = None
    if nmse_estimate:
        est = SimpleNamespace(H=[torch.full_like(H[0], float("inf"))], g=g, w=w)
    env = SimpleNamespace(power=power, _H=H, _g=g, _w=w, _noise=torch.full((2,), 5e-11), _est=est,
                          rdtype=torch.float32)
    cfg = OmegaConf.create({"tx_power_w": power, "csi_nmse": 1e300 if nmse_estimate else 0.0,
                            "scenario": {"kind": "geometric", "tx_power_w": power},
                            "csi": {"nmse": 1e300 if nmse_estimate else 0.0}})
    return SimpleNamespace(env=env, cfg=cfg, learner=SimpleNamespace(num_updates=0),
                           state=SimpleNamespace(step=1, episode=0), extra={}, resumed=False,
                           device=torch.device("cpu"), logger=SimpleNamespace(run_dir=str(tmp_path)), label="run")


@pytest.mark.parametrize("case,key,fragment", [
    ({"power": 1e308}, "tx_power_w", "P_t = 1e+308 W is not finite in the env's float32"),
    ({"nmse_estimate": True}, "csi_nmse", "the CSI estimates are not finite"),
    ({}, None, "training diverged at step 1: reward = nan"),
])
def test_a_non_finite_first_reward_names_the_input_first(tmp_path, case, key, fragment):
    """A reward that is not finite checks P_t, the noise, the channels and the CSI estimate first and
    names the key (exit 3 and failed.json as any divergence); with finite inputs it is training's."""
    from ris_thz.rundir import TrainingDiverged
    from ris_thz.training.guard import check_finite

    with pytest.raises(TrainingDiverged) as err:
        check_finite(_guard_ctx(tmp_path, **case), reward=float("nan"))
    message = str(err.value)
    record = json.loads((tmp_path / "failed.json").read_text())
    assert fragment in message and "\n" not in message
    if key is None:
        assert "lower lr" in message and "key" not in record
    else:
        assert message.startswith(f"{key}: ") and f"not training: change {key}" in message
        assert record["key"] == key and record["reason"] == "non-finite input"
