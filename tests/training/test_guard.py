"""NaN / inf guard of every trainer: stop with one line naming the step and the quantity, keep the last good
checkpoint, mark the run failed (failed.json); validation rejects before anything is written."""

from __future__ import annotations

import json

import pytest
import torch
from hydra import compose, initialize_config_dir

from hydra_cache import compose_cached
from ris_thz.checkpoint import CHECKPOINT_NAME
from ris_thz.config import CONF_DIR
from ris_thz.training import run
from ris_thz.training.state import FAILED_NAME, TrainingDiverged

from cli import cli_inprocess, error_lines

TINY = ["scenario=iid", "hop=1", "users=2", "antennas=2", "ris_elements=2", "budget=smoke", "budget.num_threads=1",
        "num_envs=4", "budget.episodes=1", "budget.episode_steps=10", "budget.eval_refine_steps=2",
        "budget.eval_channels=4", "budget.eval_polish_iters=0", "budget.checkpoint_interval=2",
        "eval_schemes=[zf_wf]", "env.norm_samples=16", "logger.log_interval=1", "budget.init_random_frames=4"]
MLP = ["network=small", "network.actor_hidden=[8,8]", "network.critic_hidden=[8,8]"]
SUMRATE = ["agent=sumrate", *MLP]
DDPG = ["agent=ddpg", *MLP, "agent.batch_size=4"]  # explicit: the default agent is sumrate


def _cfg(*overrides):
    return compose_cached("train", [*TINY, *overrides])


def _assert_failed_at(run_dir, step, quantity, kept_step):
    record = json.loads((run_dir / FAILED_NAME).read_text())
    assert record["status"] == "failed" and record["step"] == step and record["last_checkpoint_step"] == kept_step
    assert any(name.startswith(quantity) for name in record["quantities"]), record
    assert not (run_dir / "summary.json").exists()
    state = torch.load(run_dir / CHECKPOINT_NAME, weights_only=True)
    assert state["counters"]["step"] == kept_step  # the last good checkpoint, not the diverged state
    for tensor in state["agent"]["actor"].values() if "actor" in state["agent"] else []:
        assert torch.isfinite(tensor).all()
    return record


def test_nan_reward_stops_the_sumrate_loop_and_keeps_the_last_good_checkpoint(tmp_path, monkeypatch):
    from ris_thz.training.sumrate import SumRateLearner

    original = SumRateLearner.update

    def nan_at_step_5(self, env):
        losses, rate, F, theta = original(self, env)
        if self.num_updates == 5:
            rate = torch.full_like(rate, float("nan"))
        return losses, rate, F, theta

    monkeypatch.setattr(SumRateLearner, "update", nan_at_step_5)
    with pytest.raises(TrainingDiverged) as err:
        run(_cfg(*SUMRATE), tmp_path, progress=False)
    text = str(err.value)
    assert text.startswith("training diverged at step 5: reward = nan") and "\n" not in text
    assert "checkpoint.pt of step 4 kept" in text and FAILED_NAME in text
    _assert_failed_at(tmp_path, 5, "reward", 4)

    # resuming from the kept checkpoint (the cause gone) finishes the run and clears the failure mark
    monkeypatch.setattr(SumRateLearner, "update", original)
    code, stderr = cli_inprocess("ris_thz.train", f"resume={tmp_path}", hydra_dir=tmp_path / "hydra")
    assert code == 0, stderr
    assert (tmp_path / "summary.json").is_file() and not (tmp_path / FAILED_NAME).exists()


def test_nan_loss_stops_the_ddpg_loop(tmp_path, monkeypatch):
    from ris_thz.agents import ddpg

    original = ddpg.Agent.update

    def nan_loss_later(self, batch):
        losses = original(self, batch)
        if self.num_updates >= 4:
            losses = {**losses, "loss_value": torch.tensor(float("nan"))}
        return losses

    monkeypatch.setattr(ddpg.Agent, "update", nan_loss_later)
    with pytest.raises(TrainingDiverged) as err:
        run(_cfg(*DDPG), tmp_path, progress=False)
    record = json.loads((tmp_path / FAILED_NAME).read_text())
    assert f"at step {record['step']}: loss_value = nan" in str(err.value)
    _assert_failed_at(tmp_path, record["step"], "loss_value", record["last_checkpoint_step"])


@pytest.mark.parametrize("agent", [DDPG, ["agent=td3", *MLP, "agent.batch_size=4"], SUMRATE],
                         ids=["ddpg", "td3", "sumrate"])
def test_a_huge_learning_rate_stops_with_one_line_and_exit_code_3(agent, tmp_path):
    out = tmp_path / "run"
    code, stderr = cli_inprocess("ris_thz.train", *TINY, *agent, "lr=1e30", f"out_dir={out}",
                                 hydra_dir=tmp_path / "hydra")
    assert code == 3, stderr
    assert "Traceback" not in stderr
    (line,) = error_lines(stderr)
    assert line.startswith("error: training diverged at step ") and f"{out / FAILED_NAME}" in line
    assert "gradient norm = nan" in line or "loss" in line
    record = json.loads((out / FAILED_NAME).read_text())
    assert record["message"] in line and not (out / "summary.json").exists()


def test_env_check_actions_false_no_longer_succeeds_with_nan_losses(tmp_path):
    with pytest.raises(TrainingDiverged, match="training diverged at step"):
        run(_cfg(*DDPG, "lr=1e30", "env.check_actions=false"), tmp_path, progress=False)
    assert (tmp_path / FAILED_NAME).is_file()


def test_a_rejected_config_writes_nothing(tmp_path):
    out = tmp_path / "run"
    for bad in (["agent.reward_scale=nan"], ["scenario.snr_db=nan"], ["budget.max_seconds=-1"]):
        with pytest.raises(ValueError):
            run(_cfg(*DDPG, *bad), out, progress=False)
        assert not out.exists()
