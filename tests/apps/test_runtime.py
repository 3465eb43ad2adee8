"""ris_thz.runtime: the allocator setting of large batched envs is applied once, can be opted out of, changes no
number, and only envs whose per-step observation glibc would mmap ask for it (two interpreter starts in all)."""

from __future__ import annotations

import os
import platform
import subprocess
import sys

import pytest

SNIPPET = """
import os
from dataclasses import dataclass, field
import torch
from ris_thz import runtime

if os.environ["RIS_THZ_MALLOPT"] == "1":  # the env asks for it only above glibc's mmap ceiling
    from ris_thz.channel.config import ScenarioConfig
    from ris_thz.envs import EnvConfig, make_env

    @dataclass
    class Cfg:
        scenario: ScenarioConfig = field(default_factory=lambda: ScenarioConfig(kind="iid", num_hops=2, users=4,
                                                                                antennas=8, ris_elements=64))
        env: EnvConfig = field(default_factory=lambda: EnvConfig(norm_samples=8))
        seed: int = 0
        device: str = "cpu"
        num_envs: int = 1

    make_env(Cfg(), batch_size=64)     # 64 x 10,112 floats = 2.6 MB per step: glibc's default is fine
    small = runtime._applied
    make_env(Cfg(), batch_size=1024)   # 41 MB per step: above glibc's 32 MiB mmap ceiling
    print(small, runtime._applied)
on, again = runtime.reuse_large_allocations(), runtime.reuse_large_allocations()
g = torch.Generator().manual_seed(0)
x = torch.randn(1024, 10_000, generator=g)  # 41 MB: above glibc's default mmap threshold
y = torch.cat([x[:, :5000] * 2, x[:, 5000:]], -1)
print(on, again, float(y.double().sum()))
"""

glibc = pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc", reason="glibc only")


def _start(opt: str) -> subprocess.Popen:
    env = {**os.environ, "RIS_THZ_MALLOPT": opt, "OMP_NUM_THREADS": "1"}
    return subprocess.Popen([sys.executable, "-c", SNIPPET], stdout=subprocess.PIPE, text=True, env=env)


def _words(proc: subprocess.Popen) -> list[str]:
    out, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0
    return out.split()


@glibc
def test_applied_by_large_envs_only_once_opt_out_and_same_numbers():
    procs = _start("1"), _start("0")  # side by side: two interpreter starts for the price of one
    on, off = (_words(p) for p in procs)
    assert on[:2] == ["None", str(64 << 20)]  # a training run's 64 envs leave the allocator alone; 1024 envs set it
    assert on[2:4] == ["True", "True"]  # in effect, and calls after the first say so too (idempotent)
    assert off[:2] == ["False", "False"]  # RIS_THZ_MALLOPT=0: glibc defaults kept
    assert on[-1] == off[-1]  # an allocator setting: the same numbers bit for bit


def test_serial_lapack_one_thread_numbers_and_restores_the_thread_count():
    """The precoders' small solves run on one intra-op thread: the result equals a one-thread run's bit for bit,
    the caller's thread count is restored (also when the call raises), and at one thread it is the plain call."""
    import torch

    from ris_thz.runtime import serial_lapack, small_inv, small_solve

    before = torch.get_num_threads()
    gen = torch.Generator().manual_seed(0)
    h = torch.randn(16, 6, 4, dtype=torch.complex64, generator=gen)
    gram = h @ h.mH + 0.1 * torch.eye(6)
    try:
        torch.set_num_threads(1)
        ref_inv, ref_solve = torch.linalg.inv(gram), torch.linalg.solve(gram, h)
        torch.set_num_threads(2)
        assert torch.equal(small_inv(gram), ref_inv) and torch.equal(small_solve(gram, h), ref_solve)
        assert torch.get_num_threads() == 2
        seen = []
        serial_lapack(lambda: seen.append(torch.get_num_threads()))()
        assert seen == [1] and torch.get_num_threads() == 2
        with pytest.raises(RuntimeError):
            small_inv(torch.zeros(2, 3))  # not square
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
