"""Session-wide test set-up: Hydra composition memoised (:mod:`hydra_cache`)."""

from __future__ import annotations

import os

import pytest

if os.environ.get("PYTEST_XDIST_WORKER"):
    # one torch thread per worker (and per subprocess a test starts): two workers with two threads each on two
    # cores oversubscribe them, and MKL's small LAPACK calls then spend their time synchronising (docs/speed.md)
    os.environ["OMP_NUM_THREADS"] = os.environ["MKL_NUM_THREADS"] = "1"
    import torch

    torch.set_num_threads(1)

from hydra_cache import figures_compose


@pytest.fixture(scope="session", autouse=True)
def memoised_figure_composition():
    """``ris_thz.experiments.runner.compose`` memoised for every test (figure runs compose the same (panel, curve)
    configs several times; each call still gets its own copy)."""
    from ris_thz.experiments import runner

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(runner, "compose", figures_compose)
        yield


@pytest.fixture(autouse=True)
def root_logging_restored():
    """No handler a test added stays on the root logger (and its level is restored): an app run in this process
    (Hydra's job logging) adds a FileHandler on its run dir's ``<app>.log``, which would stay attached after the
    test and fail a later test of the same worker that logs once that dir is gone. (pytest's own capture
    handlers come and go with each test phase.)"""
    import logging

    root = logging.getLogger()
    handlers, level = list(root.handlers), root.level
    yield
    for handler in root.handlers[:]:
        if handler not in handlers:
            root.removeHandler(handler)
            handler.close()
    root.setLevel(level)
