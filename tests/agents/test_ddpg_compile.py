"""``agent.compile``: the torch.compile'd DDPG update gives the eager update's parameters (float tolerance)."""

from __future__ import annotations

import shutil
import time
from dataclasses import replace

import pytest
import torch
from tensordict import TensorDict

from ris_thz.agents.config import AgentConfig, NetworkConfig
from ris_thz.agents.ddpg import make_agent

OBS, ACT, W = 12, 6, 8
COMPILE_BUDGET_S = 60.0  # an inductor compile slower than this on the test machine: skipped, not failed


def _agent(cfg: AgentConfig, backend: str, device: str = "cpu"):
    torch.manual_seed(0)
    net = NetworkConfig(actor_hidden=[16, 16], critic_hidden=[16, 16])
    agent = make_agent(OBS, ACT, cfg, net, num_envs=4, device=torch.device(device))
    agent.compile_backend = backend
    return agent


def _batches(n: int, device: str = "cpu") -> list[TensorDict]:
    g = torch.Generator().manual_seed(1)
    return [TensorDict({
        "observation": torch.randn(W, OBS, generator=g), "action": torch.rand(W, ACT, generator=g) * 2 - 1,
        "next": {"observation": torch.randn(W, OBS, generator=g), "reward": torch.randn(W, 1, generator=g),
                 "done": torch.zeros(W, 1, dtype=torch.bool),
                 "terminated": torch.rand(W, 1, generator=g) < 0.3}}, [W]).to(device) for _ in range(n)]


def _compare(cfg: AgentConfig, backend: str, device: str = "cpu", updates: int = 4,
             budget_s: float | None = None) -> float:
    """Eager and compiled agents through the same updates (train mode, then one eval-mode update: batch norm's
    other graph); returns the seconds of the compiled agent's first update (the compile), skipping the test when
    that exceeds ``budget_s``."""
    eager = _agent(replace(cfg, compile=False), backend, device)
    compiled = _agent(replace(cfg, compile=True), backend, device)
    first = None
    for i, batch in enumerate(_batches(updates, device)):
        for agent in (eager, compiled):
            agent.train(i < updates - 1)
        a = eager.update(batch.clone())
        t0 = time.perf_counter()
        b = compiled.update(batch.clone())
        if first is None:
            first = time.perf_counter() - t0
            if budget_s is not None and first > budget_s:
                pytest.skip(f"inductor's first compile took {first:.0f} s > {budget_s:.0f} s on this machine")
        for key in a:
            torch.testing.assert_close(b[key], a[key], rtol=1e-5, atol=1e-6, equal_nan=True)
    sa, sb = eager.state_dict()["loss"], compiled.state_dict()["loss"]
    assert sa.keys() == sb.keys()
    for key in sa:  # actor, critic, their targets and batch-norm statistics
        torch.testing.assert_close(sb[key], sa[key], rtol=1e-5, atol=1e-6, msg=key)
    moved = [k for k in sa if "weight" in k and not k.startswith("target_")]
    assert moved and compiled._fast._value_core is not compiled._fast._loss_value  # the compiled path ran
    return first


@pytest.mark.parametrize("gamma", [0.0, 0.99])
def test_compiled_update_graph_equals_eager(gamma):
    """The captured graphs (dynamo + AOTAutograd, no code generation: no C compiler needed)."""
    _compare(AgentConfig(gamma=gamma, batch_size=W), "aot_eager")


@pytest.mark.slow
def test_compiled_update_inductor_equals_eager():
    """The default inductor backend, as ``agent.compile=true`` runs it (CPU code generation needs a C++ compiler;
    a first compile slower than the budget -- a cold cache on a busy machine -- skips: not a failure of the path)."""
    if not any(shutil.which(cc) for cc in ("g++", "c++", "clang++")):
        pytest.skip("torch.compile's inductor needs a C++ compiler on the CPU; none on PATH")
    _compare(AgentConfig(gamma=0.99, batch_size=W), "inductor", budget_s=COMPILE_BUDGET_S)


@pytest.mark.cuda
@pytest.mark.skipif(not torch.cuda.is_available(), reason="CUDA only: compile_mode=reduce-overhead's CUDA graphs")
def test_compiled_update_cuda_graphs_equal_eager():
    _compare(AgentConfig(gamma=0.99, batch_size=W, compile_mode="reduce-overhead"), "inductor", device="cuda")


@pytest.mark.parametrize("field,value", [("compile", "yes"), ("compile_mode", "fast")])
def test_bad_compile_settings_are_one_line_errors(field, value):
    with pytest.raises(ValueError, match=rf"^agent\.{field}: must be (true or false|null or one of \['default')"):
        _agent(replace(AgentConfig(), **{field: value}), "inductor")
