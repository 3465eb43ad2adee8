"""Process-level runtime settings (a utility: no ris_thz imports).

:func:`serial_lapack` -- the batched small-matrix solves of the precoders (K x K Gram inverses, M x M WMMSE
systems, the max-min power systems) with one intra-op thread. With two, MKL threads each 32 x 32 LAPACK call
and spends its time synchronising: ``torch.linalg.inv`` of 64 complex 32 x 32 matrices took 6 ms on one thread and
0.5-1 s on two on this 2-core machine with other jobs running (docs/speed.md); that inverse is in every step of
the K = 32 env (RZF). One thread computes each matrix on its own, so the numbers equal a one-thread run's (they
differ from a multi-thread MKL run's in the last digits).

:func:`reuse_large_allocations` -- glibc serves every allocation above its mmap threshold (at most 32 MiB by
default) with a fresh ``mmap`` and returns it with ``munmap`` when freed, so a tensor of that size made every
step costs one page fault per 4 KiB page, every step. The batched env's flat observation is such a tensor
(B = 1024 envs x 10,112 features x 4 B = 41 MB at M = 8, K = 4, N_i = 64, I = 2): its ``torch.cat`` spent most of
its time in page faults. Raising the mmap and trim thresholds keeps such blocks in the heap and reuses them
(measured: 20k -> 47k env steps/s at B = 1024, 2 threads, same numbers bit for bit; docs/speed.md). Up to the
trim threshold of freed memory stays with the process instead of going back to the OS, and the heap fragments
more: applied process-wide to a K = 32 training run (64 envs, whose observation is 3.7 MB) it raised the peak
resident size from 1.74 to 2.1-2.3 GiB for no speed. So :func:`ris_thz.envs.make_env` applies it only for an env
whose per-step observation exceeds glibc's mmap ceiling (:data:`GLIBC_MMAP_CEILING_BYTES`); nothing else does.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import os
from collections.abc import Callable
from typing import TypeVar

import torch

M_TRIM_THRESHOLD = -1  # glibc malloc.h
M_MMAP_THRESHOLD = -3
GLIBC_MMAP_CEILING_BYTES = 32 << 20  # the largest mmap threshold glibc's dynamic rule reaches on 64-bit
# 64 MiB: above the B = 1024 observation (41 MB) and glibc's 32 MiB ceiling, small enough that what the heap keeps
# stays small; trim at twice that, so a freed per-step block is not handed back to the OS only to fault in again
# on the next step.
MMAP_THRESHOLD_BYTES = 64 << 20
TRIM_THRESHOLD_BYTES = 128 << 20

_applied: int | None = None


def usable_cores() -> int:
    """The CPU cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def reuse_large_allocations(threshold_bytes: int = MMAP_THRESHOLD_BYTES) -> bool:
    """Keep allocations up to ``threshold_bytes`` in glibc's heap (``mallopt`` of the mmap threshold, the trim
    threshold at twice it).

    Returns whether the setting is in effect: False off glibc (macOS, musl: a no-op there) or when the
    environment variable ``RIS_THZ_MALLOPT=0`` opts out. Idempotent."""
    global _applied
    if _applied is not None:
        return _applied == threshold_bytes
    if os.environ.get("RIS_THZ_MALLOPT", "1") == "0":
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    ok = bool(mallopt(M_MMAP_THRESHOLD, threshold_bytes)) and bool(mallopt(M_TRIM_THRESHOLD, 2 * threshold_bytes))
    if ok:
        _applied = threshold_bytes
    return ok



_F = TypeVar("_F", bound=Callable)


def serial_lapack(fn: _F) -> _F:
    """``fn`` run with one torch intra-op thread (restored afterwards; a no-op when there is one already). For the
    batched LAPACK calls on small matrices, where threading inside each call costs more than it gains.
    ``RIS_THZ_SERIAL_LAPACK=0`` in the environment (read at import) leaves ``fn`` as it is."""
    if os.environ.get("RIS_THZ_SERIAL_LAPACK", "1") == "0":
        return fn

    @functools.wraps(fn)
    def call(*args, **kwargs):
        threads = torch.get_num_threads()
        if threads == 1:
            return fn(*args, **kwargs)
        torch.set_num_threads(1)
        try:
            return fn(*args, **kwargs)
        finally:
            torch.set_num_threads(threads)

    return call  # type: ignore[return-value]


# the precoders' batched small-matrix LAPACK calls (beamforming.linear / wmmse / maxmin / wideband)
small_inv = serial_lapack(torch.linalg.inv)
small_solve = serial_lapack(torch.linalg.solve)
small_eigvals = serial_lapack(torch.linalg.eigvals)


# ---- the machine: memory, devices --------------------------------------------------------
def machine_memory(device: str) -> tuple[int, int] | None:
    """(available, total) bytes where the replay buffer lives (CPU RAM + swap, or the GPU); None if unknown."""
    if str(device).startswith("cuda"):
        try:
            free, total = torch.cuda.mem_get_info(torch.device(device))
            return int(free), int(total)
        except Exception:  # noqa: BLE001  (no CUDA: resolve_device reports it)
            return None
    try:
        info = {}
        with open("/proc/meminfo") as f:
            for line in f:
                name, _, rest = line.partition(":")
                info[name] = int(rest.split()[0]) * 1024
        return info["MemAvailable"] + info.get("SwapFree", 0), info["MemTotal"] + info.get("SwapTotal", 0)
    except (OSError, KeyError, ValueError, IndexError):
        try:
            total = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
            return total, total
        except (ValueError, OSError, AttributeError):
            return None


def resolve_device(device: str) -> torch.device:
    """``cpu``, ``cuda`` or ``cuda:N`` as a torch.device; a ValueError naming ``device`` otherwise."""
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError):
        raise ValueError(f"device: expected 'cpu', 'cuda' or 'cuda:N', got {device!r}") from None
    if dev.type not in ("cpu", "cuda"):
        raise ValueError(f"device: expected 'cpu', 'cuda' or 'cuda:N', got {device!r}")
    if dev.type == "cuda":
        if not torch.cuda.is_available():
            raise ValueError(f"device: {device!r} requested but CUDA is not available (use device=cpu)")
        if dev.index is not None and dev.index >= torch.cuda.device_count():
            raise ValueError(f"device: {device!r} requested but only {torch.cuda.device_count()} GPU(s) exist")
    return dev
