"""Session-wide test set-up: Hydra composition memoised (:mod:`hydra_cache`)."""

from __future__ import annotations

import pytest

from hydra_cache import figures_compose


@pytest.fixture(scope="session", autouse=True)
def memoised_figure_composition():
    """``ris_thz.experiments.runner.compose`` memoised for every test (figure runs compose the same (panel, curve)
    configs several times; each call still gets its own copy)."""
    from ris_thz.experiments import runner

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(runner, "compose", figures_compose)
        yield
