"""Hydra composition memoised for the test session: composing dominates many tests (0.2-1 s each) and the same
override lists come back (a figure run composes each (panel, curve) config again for its metadata, test files
compose the same base configs). Each call returns a deep copy, so a test that changes its config changes no
other test's.

The key is everything a composition reads: the config name, the overrides, Hydra's version base, the config
search path with the size and modification time of every file in its directories, and the ConfigStore's entries;
the same key composes the same config (Hydra's runtime node, which holds the working directory, is not part of
the result: ``return_hydra_config=True`` is not memoised). Errors are not memoised (each call raises afresh).
"""

from __future__ import annotations

import copy
import os
from typing import Any

from omegaconf import DictConfig

_COMPOSED: dict[tuple, DictConfig] = {}


def _files_key(root: str) -> tuple:
    """Every file below ``root`` with its size and modification time (an edited file changes the key)."""
    out = []
    for folder, _, names in os.walk(root):
        for name in names:
            path = os.path.join(folder, name)
            try:
                st = os.stat(path)
            except OSError:
                continue
            out.append((os.path.relpath(path, root), st.st_mtime_ns, st.st_size))
    return tuple(sorted(out))


def _store_key(node: Any, prefix: str = "") -> tuple:
    """The ConfigStore's entries by name and object identity (a re-registered schema changes the key)."""
    if isinstance(node, dict):
        return tuple(item for k in sorted(node) for item in _store_key(node[k], f"{prefix}/{k}"))
    return ((prefix, id(node)),)


def compose_cached(config_name: str, overrides=()) -> DictConfig:
    """``hydra.compose(config_name, overrides)`` under the caller's Hydra (an ``initialize_*`` block, an app), else
    under ``conf/`` (``initialize_config_dir(CONF_DIR, version_base=None)``, as the tests and
    :func:`ris_thz.experiments.runner.compose` do), memoised: a deep copy of the first composition."""
    from hydra import compose, initialize_config_dir
    from hydra import version as hydra_version
    from hydra.core.config_store import ConfigStore
    from hydra.core.global_hydra import GlobalHydra

    from ris_thz.config import CONF_DIR

    gh = GlobalHydra.instance()
    if not gh.is_initialized():
        with initialize_config_dir(config_dir=CONF_DIR, version_base=None):
            return compose_cached(config_name, overrides)
    overrides = list(overrides)
    search = tuple((e.provider, e.path, _files_key(e.path[len("file://"):]) if e.path.startswith("file://") else ())
                   for e in gh.config_loader().get_search_path().get_path())
    key = (config_name, tuple(overrides), str(hydra_version.getbase()), search,
           _store_key(ConfigStore.instance().repo))
    if key not in _COMPOSED:
        _COMPOSED[key] = compose(config_name, overrides=overrides)
    return copy.deepcopy(_COMPOSED[key])


def figures_compose(overrides: list[str]) -> DictConfig:
    """:func:`ris_thz.experiments.runner.compose` (``conf/figures.yaml`` with ``overrides``), memoised."""
    from ris_thz.experiments import config as _schema  # noqa: F401  (registers figures_schema, as runner does)

    return compose_cached("figures", overrides)


# a tiny iid DDPG run (seconds): the training tests' base
TINY_TRAIN = [
    "agent=ddpg", "scenario=iid", "hop=1", "users=2", "antennas=2", "ris_elements=2", "budget=smoke", "num_envs=8",
    "network=small", "network.actor_hidden=[32,32]", "network.critic_hidden=[32,32]", "eval_schemes=[zf_wf]",
    "env.norm_samples=64", "agent.batch_size=32", "logger.log_interval=5",
]


def tiny_train_cfg(*overrides: str) -> DictConfig:
    return compose_cached("train", [*TINY_TRAIN, *overrides])
