"""Checkpoints are plain data read with torch.load(weights_only=True): a crafted pickle never runs."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir

from ris_thz.checkpoint import CHECKPOINT_NAME, load_checkpoint, plain_state, save_checkpoint
from ris_thz.config import CONF_DIR
from ris_thz.training import run

from cli import EVALUATE_BASE, TRAIN_BASE, assert_one_line_error, cli_subprocess


class Payload:
    """Unpickling this writes ``marker``: what a malicious shared checkpoint would do."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return exec, (f"open({self.marker!r}, 'w').write('the payload ran')",)


def malicious_checkpoint(path, marker):
    """A file shaped like a ris_thz checkpoint whose pickle runs code at load time."""
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"format_version": 1, "config": {"agent": {"algorithm": "ddpg"}}, "agent": Payload(marker)}, path)
    return path


def test_the_payload_is_real_and_weights_only_loading_refuses_it(tmp_path):
    control = malicious_checkpoint(tmp_path / "control.pt", tmp_path / "control_marker")
    torch.load(control, weights_only=False)  # the unsafe load this module no longer does
    assert (tmp_path / "control_marker").exists(), "the crafted pickle must really run code"

    marker = tmp_path / "marker"
    bad = malicious_checkpoint(tmp_path / "run" / CHECKPOINT_NAME, marker)
    for path in (bad, bad.parent):  # a file, or a run dir holding it
        with pytest.raises(ValueError) as err:
            load_checkpoint(path, key="resume")
        text = str(err.value)
        assert text.startswith("resume: refusing to load") and "exec" in text and "\n" not in text
    assert not marker.exists()


def test_a_malicious_checkpoint_does_not_run_through_train_resume_or_evaluate(tmp_path):
    marker = tmp_path / "marker"
    run_dir = tmp_path / "shared_run"
    malicious_checkpoint(run_dir / CHECKPOINT_NAME, marker)
    proc = cli_subprocess("ris_thz.train", *TRAIN_BASE, f"resume={run_dir}", tmp=tmp_path / "train")
    line = assert_one_line_error(proc.returncode, proc.stderr, "resume", "not a plain-data checkpoint")
    assert "exec" in line and not marker.exists()
    assert sorted(p.name for p in run_dir.iterdir()) == [CHECKPOINT_NAME]  # nothing written beside it

    proc = cli_subprocess("ris_thz.evaluate", *EVALUATE_BASE, "schemes=[zf_wf,ddpg]",
                          f"checkpoint={run_dir / CHECKPOINT_NAME}", f"out_dir={tmp_path / 'eval'}",
                          tmp=tmp_path / "evaluate")
    assert_one_line_error(proc.returncode, proc.stderr, "checkpoint", "not a plain-data checkpoint")
    assert not marker.exists() and not (tmp_path / "eval").exists()


def test_truncated_or_foreign_files_are_one_line_errors(tmp_path):
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes(b"PK\x03\x04 not a zip")
    with pytest.raises(ValueError, match=r"^checkpoint: cannot read .*truncated\.pt") as err:
        load_checkpoint(truncated)
    assert "\n" not in str(err.value)
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(2)}, foreign)
    with pytest.raises(ValueError, match="is not a ris_thz training checkpoint"):
        load_checkpoint(foreign)
    with pytest.raises(ValueError, match=r"^resume: run dir .* has no checkpoint\.pt"):
        load_checkpoint(tmp_path, key="resume")


def test_plain_state_converts_numpy_and_refuses_objects(tmp_path):
    path = save_checkpoint(tmp_path / "c.pt", {"stats": {"loc": np.zeros(3, dtype=np.float32), "n": np.int64(4)},
                                               "dims": (2, torch.Size([3])), "rng": torch.get_rng_state()})
    state = load_checkpoint(path)
    assert torch.equal(state["stats"]["loc"], torch.zeros(3)) and state["stats"]["n"] == 4
    assert state["dims"] == (2, torch.Size([3]))
    with pytest.raises(TypeError, match=r"checkpoint\.agent\.opt: a checkpoint holds plain data only"):
        plain_state({"agent": {"opt": Payload(tmp_path / "m")}})
    assert not (tmp_path / "m").exists()


AGENTS = {
    "ddpg": ["agent=ddpg", "network=small", "network.actor_hidden=[8,8]", "network.critic_hidden=[8,8]",
             "agent.batch_size=4"],
    "td3": ["agent=td3", "network=small", "network.actor_hidden=[8,8]", "network.critic_hidden=[8,8]",
            "agent.batch_size=4"],
    "ddpg_paper_ou_vecnorm": ["agent=ddpg_paper", "agent.exploration=ou", "network=small",
                              "network.actor_hidden=[8,8]", "network.critic_hidden=[8,8]", "agent.batch_size=4",
                              "env.normalization=vecnorm"],
    "sumrate_gnn": ["agent=sumrate", "network=gnn", "network.hidden=8", "env.normalization=none"],
}
TINY = ["scenario=iid", "hop=1", "users=2", "antennas=2", "ris_elements=2", *TRAIN_BASE, "num_envs=4",
        "budget.episodes=1", "budget.episode_steps=4", "budget.eval_refine_steps=2", "budget.eval_channels=4",
        "budget.eval_polish_iters=0", "eval_schemes=[zf_wf]", "env.norm_samples=16", "logger.log_interval=2",
        "budget.init_random_frames=4"]


@pytest.mark.parametrize("agent", sorted(AGENTS))
def test_every_agents_checkpoint_is_plain_data(agent, tmp_path):
    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        cfg = compose("train", overrides=[*TINY, *AGENTS[agent]])
    run(cfg, tmp_path, progress=False)
    state = torch.load(tmp_path / CHECKPOINT_NAME, weights_only=True)  # raises on any non-plain object
    assert {"config", "agent", "counters", "torch_rng", "lrs"} <= set(state)


def test_evaluate_refuses_a_checkpoint_of_other_sizes_before_writing(tmp_path):
    from ris_thz.evaluate import evaluate

    with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
        run(compose("train", overrides=[*TINY, *AGENTS["sumrate_gnn"]]), tmp_path / "train", progress=False)
        cfg = compose("evaluate", overrides=["scenario=iid", "hop=1", "users=2", "antennas=2", "ris_elements=4",
                                             "num_channels=2", "schemes=[zf_wf,policy]",
                                             f"checkpoint={tmp_path / 'train'}"])
    with pytest.raises(ValueError, match=r"^checkpoint: the policy was trained for ris_elements=2, this evaluation "
                                         r"has ris_elements=4; pass ris_elements=2$"):
        evaluate(cfg, tmp_path / "eval")
    assert not (tmp_path / "eval").exists()
