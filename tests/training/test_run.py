"""End-to-end training runs on a tiny iid problem (seconds each): files, resume, learning, loggers, errors."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import pytest
import torch
from hydra import compose, initialize_config_dir

from hydra_cache import TINY_TRAIN as TINY
from hydra_cache import compose_cached, tiny_train_cfg
from ris_thz.config import CONF_DIR
from ris_thz.config import effective_config, resolve_device
from ris_thz.evaluation import heldout_set as heldout_channels
from ris_thz.training import run



def _cfg(*overrides):
    return tiny_train_cfg(*overrides)


def _rows(path):
    with open(path / "metrics.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_smoke_run_writes_metrics_checkpoint_and_summary(tmp_path):
    summary = run(_cfg(), tmp_path, progress=False)
    for name in ("config.yaml", "run_info.json", "metrics.csv", "checkpoint.pt", "summary.json"):
        assert (tmp_path / name).is_file(), name
    rows = _rows(tmp_path)
    assert [int(r["step"]) for r in rows] == [5, 10, 15, 20, 25, 30, 35, 40]
    assert {"reward", "average_reward", "loss_actor", "loss_value", "lr_actor", "lr_critic", "throughput_gbps"} <= set(rows[0])
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["label"] == "ddpg_heldout" and "ddpg_online" not in on_disk["schemes"]
    assert {"zf_wf", "ddpg_heldout"} <= set(on_disk["schemes"])
    assert on_disk["best_classical"] == "zf_wf" and on_disk["ratio_to_best_classical"] > 0
    assert summary["train"]["env_steps"] == 40 and summary["train"]["frames"] == 320


def test_resume_continues_the_step_count(tmp_path, monkeypatch):
    from ris_thz.agents import ddpg

    calls = {"n": 0}
    original = ddpg.Agent.update

    def crash_after_a_while(self, batch):
        calls["n"] += 1
        if calls["n"] > 25:  # 1 update per env step from step 8 -> crash at step ~33, past the checkpoint at 20
            raise KeyboardInterrupt
        return original(self, batch)

    monkeypatch.setattr(ddpg.Agent, "update", crash_after_a_while)
    with pytest.raises(KeyboardInterrupt):
        run(_cfg("budget.checkpoint_interval=20", "agent.updates_per_batch=1"), tmp_path, progress=False)
    assert not (tmp_path / "summary.json").exists()
    state = torch.load(tmp_path / "checkpoint.pt", weights_only=False)
    assert state["counters"]["step"] == 20
    monkeypatch.setattr(ddpg.Agent, "update", original)
    summary = run(_cfg(f"resume={tmp_path}", "agent.updates_per_batch=1"), "ignored", progress=False)
    assert summary["train"]["env_steps"] == 40  # 20 before the crash + 20 after
    steps = [int(r["step"]) for r in _rows(tmp_path)]
    assert steps == [5, 10, 15, 20, 25, 30, 35, 40]  # rows after the checkpoint were replaced, not duplicated
    assert (tmp_path / "summary.json").is_file()


def test_ddpg_policy_beats_the_random_phase_floor(tmp_path):
    """A real learning test: the trained deterministic actor's single action (no best-of-T search) on a fixed
    pool of channels (online mode) against uniformly random phases with the same closed-form precoder."""
    from ris_thz.training import evaluate_policy
    from ris_thz.beamforming import solve
    from ris_thz.channel import make_generator, tx_power_w
    from ris_thz.channel.config import as_scenario_config as scenario_from_cfg

    torch.manual_seed(0)
    cfg = _cfg("mode=online", "users=2", "antennas=2", "ris_elements=4", "budget.eval_channels=4",
               "budget.episodes=2", "budget.episode_steps=150", "budget.init_random_frames=64",
               "agent.updates_per_batch=2", "agent.exploration_annealing_frames=600", "eval_schemes=[]",
               "network.actor_hidden=[64,64]", "network.critic_hidden=[64,64]", "lr=1e-3",
               "budget.checkpoint_interval=1000")
    run(cfg, tmp_path, progress=False)
    eff = effective_config(cfg)
    pool, _ = heldout_channels(eff, torch.device("cpu"))
    policy_rate, F, phases = evaluate_policy(tmp_path, pool, refine_steps=1)
    scenario = scenario_from_cfg(eff.scenario)
    floors = [solve("random", pool, power=tx_power_w(scenario), generator=make_generator(s)).sum_rate.mean()
              for s in range(8)]
    floor = float(torch.stack(floors).mean())
    assert float(policy_rate.mean()) > floor + 0.5, (float(policy_rate.mean()), floor)
    assert F.shape == (4, 2, 2) and phases[0].shape == (4, 4)
    assert torch.allclose(phases[0].abs(), torch.ones(4, 4), atol=1e-4)  # feasible: unit modulus


SUMRATE = [o for o in TINY if not o.startswith(("agent", "network"))] + ["agent=sumrate"]  # its own GNN


@pytest.mark.parametrize("overrides", [TINY + ["budget.eval_refine_steps=3", "agent.eval_noise_sigma=0.1"], SUMRATE])
def test_the_run_evaluates_the_learner_it_holds_as_its_checkpoint_would(tmp_path, overrides):
    """Brute-force twin: the summary's held-out result and single action (the run evaluates the learner it
    holds) equal the same evaluation of the policy read back from its checkpoint, bit for bit."""
    from ris_thz.training import evaluate_policy

    cfg = compose_cached("train", [*overrides, "budget.episodes=1", "budget.episode_steps=10",
                                   "budget.eval_polish_iters=0"])
    summary = run(cfg, tmp_path, progress=False)
    eff = effective_config(cfg)
    channels, _ = heldout_channels(eff, torch.device("cpu"))
    best = evaluate_policy(tmp_path, channels)[0]  # the run's own refine steps and evaluation noise
    single = evaluate_policy(tmp_path, channels, refine_steps=1, noise_sigma=0.0)[0]
    label = summary["label"]
    assert summary["schemes"][label]["mean_sum_rate"] == pytest.approx(float(best.double().mean()), rel=1e-12, abs=0)
    assert summary["policy_single_action"]["mean_sum_rate"] == float(single.double().mean())
    with pytest.raises(ValueError, match=r"^channels: the policy was trained for hop=1, this channel set has hop=2"):
        from ris_thz.channel import ScenarioConfig, make_generator, sample_channels

        two = sample_channels(ScenarioConfig(kind="iid", num_hops=2, users=2, antennas=2, ris_elements=2), 4,
                              generator=make_generator(0))
        evaluate_policy(tmp_path, two, refine_steps=1)


@pytest.mark.parametrize("mode", ["disabled", "offline"])
def test_wandb_works_for_two_jobs_in_one_process(tmp_path, monkeypatch, mode):
    pytest.importorskip("wandb")
    monkeypatch.setenv("WANDB_DIR", str(tmp_path / "wandb"))
    monkeypatch.setenv("WANDB_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("WANDB_CONFIG_DIR", str(tmp_path / "config"))
    monkeypatch.delenv("WANDB_MODE", raising=False)
    short = ["logger=wandb", f"logger.mode={mode}", "budget.episodes=1", "budget.episode_steps=6",
             "budget.eval_refine_steps=2", "budget.init_random_frames=8", "budget.checkpoint_interval=100"]
    for job in range(2):
        summary = run(_cfg(*short, f"seed={job}"), tmp_path / f"job{job}", progress=False)
        assert summary["train"]["env_steps"] == 6
        assert (tmp_path / f"job{job}" / "metrics.csv").is_file()
    if mode == "offline":
        assert len(list((tmp_path / "wandb" / "wandb").glob("offline-run-*"))) == 2


def test_device_errors_are_clear():
    with pytest.raises(ValueError, match="device"):
        resolve_device("tpu")
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="CUDA is not available"):
            resolve_device("cuda:0")


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA GPU")
def test_smoke_run_on_cuda(tmp_path):
    summary = run(_cfg("device=cuda"), tmp_path, progress=False)
    assert summary["train"]["env_steps"] == 40


def test_cli_bad_input_is_one_line_and_nonzero(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "ris_thz.train", *TINY, "mode=sideways", f"out_dir={tmp_path}"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "error: mode: expected one of ['heldout', 'online']" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_the_app_returns_its_objective_for_a_sweeper(tmp_path):
    """``hydra_main`` returns the run's ``objective`` (what a Hydra sweeper optimises), each one read from the
    summary.json the run wrote; the key changes no number of the run (same seed, same summary)."""
    from ris_thz.evaluation.summary import objective_value
    from ris_thz.train import hydra_main

    app = hydra_main.__wrapped__  # the app under clean_errors, without Hydra's command line
    extra = ["eval_schemes=[zf_wf,ao]", "budget.eval_polish_iters=2"]
    values = {}
    for objective in ("ratio", "policy_plus_ao"):
        values[objective] = app(_cfg(*extra, f"objective={objective}", f"out_dir={tmp_path / objective}"))
    first = json.loads((tmp_path / "ratio" / "summary.json").read_text())
    second = json.loads((tmp_path / "policy_plus_ao" / "summary.json").read_text())
    rates = lambda s: ({k: v["mean_sum_rate"] for k, v in s["schemes"].items()},  # noqa: E731  (not the timings)
                       s["policy_refined"]["policy_start"]["mean_sum_rate"])
    assert rates(first) == rates(second)
    best = first["best_classical"]
    assert isinstance(values["ratio"], float)
    assert values["ratio"] == first["policy_single_action"]["ratio_to"][best] > 0
    assert values["policy_plus_ao"] == (first["policy_refined"]["policy_start"]["mean_sum_rate"]
                                        / first["schemes"][best]["mean_sum_rate"])
    assert objective_value(first, "rate") == first["policy_single_action"]["mean_sum_rate"]


def test_an_objective_the_summary_lacks_is_refused_not_made_up():
    from ris_thz.evaluation.summary import objective_value

    summary = {"best_classical": "zf_wf", "schemes": {"zf_wf": {"mean_sum_rate": 2.0}},
               "policy_single_action": {"mean_sum_rate": 1.0, "ratio_to": {"zf_wf": 0.5}}}
    assert objective_value(summary, "ratio") == 0.5
    with pytest.raises(ValueError, match=r"^objective: policy_plus_ao is not in this run's summary"):
        objective_value(summary, "policy_plus_ao")
    with pytest.raises(ValueError, match=r"^objective: ratio is not in this run's summary"):
        objective_value({"policy_single_action": {"mean_sum_rate": 1.0}}, "ratio")
    with pytest.raises(ValueError, match=r"^objective: rate of this run is nan"):
        objective_value({"policy_single_action": {"mean_sum_rate": float("nan")}}, "rate")


def test_a_failed_run_returns_no_score(tmp_path):
    from ris_thz.train import hydra_main

    with pytest.raises(SystemExit) as exit_:  # a bad input: exit code 2, before anything is written
        hydra_main.__wrapped__(_cfg("objective=best", f"out_dir={tmp_path / 'run'}"))
    assert exit_.value.code == 2 and not (tmp_path / "run").exists()
