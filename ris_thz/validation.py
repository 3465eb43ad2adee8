"""The apps' rules on a composed config, checked before anything is written: every numeric field for NaN / inf
and range, the message naming the key the user typed (``hop``, not ``scenario.num_hops``: :func:`short_key`) and
the allowed range; warnings for suspicious but legal values. The ranges themselves sit with their packages
(:mod:`ris_thz.channel.ranges`, :func:`ris_thz.agents.config.check_agent`, field metadata of ``EnvConfig`` /
``BudgetConfig``), all read through the one checker :class:`ris_thz.schema.Checks`.

* :func:`validate_train_config` / :func:`validate_evaluate_config` / :func:`check_objective`;
* :func:`agent_env_keys` -- the agent preset -> env key resolution (one place).
"""

from __future__ import annotations

import logging
import math
import re

from omegaconf import DictConfig, OmegaConf

from .channel.ranges import (TX_POWER_MAX_W, TX_POWER_TEXT, check_csi, check_physical, check_ris_hardware_knobs,
                             check_scenario, min_distance_m)
from .agents.config import BudgetConfig, check_agent, check_network
from .channel.network import check_network_distances
from .envs.config import EnvConfig, resolve_auto
from .schema import ABSENT, Checks

log = logging.getLogger("ris_thz.config")  # the apps' config warnings, one logger


# The train app's return value, for Hydra sweepers (ris_thz.evaluation.summary.objective_value): the held-out
# single action / the best classical scheme of the run, its mean sum rate, or that action refined by AO / the
# best classical scheme.
OBJECTIVES = ("ratio", "rate", "policy_plus_ao")


AGENT_ENV_KEYS = ("action_mode", "phases_precoder")  # what an agent preset may choose for the env


def agent_env_keys(cfg: DictConfig) -> dict[str, str]:
    """Concrete ``env.action_mode`` / ``env.phases_precoder``: an explicit ``env.<key>`` wins over the agent
    preset's ``agent.env_overrides``, which wins over ``auto`` (full; zf_wf for K <= M, else rzf)."""
    preset = dict(cfg.agent.env_overrides or {})
    unknown = [key for key in preset if key not in AGENT_ENV_KEYS]
    if unknown:
        raise ValueError(f"agent.env_overrides: only {list(AGENT_ENV_KEYS)} can be set by an agent preset, "
                         f"got {unknown}")
    env = resolve_auto(EnvConfig(**{k: cfg.env[k] for k in AGENT_ENV_KEYS}), users=int(cfg.scenario.users),
                       antennas=int(cfg.scenario.antennas), preset=preset)
    return {key: getattr(env, key) for key in AGENT_ENV_KEYS}


_INTERPOLATION = re.compile(r"^\$\{([A-Za-z_][\w.]*)\}$")


def short_key(cfg: DictConfig, path: str) -> str:
    """The key a user types for the dotted ``path``: plain interpolations are followed to their source
    (``scenario.num_hops: ${hop}`` -> ``hop``, ``agent.actor_lr: ${lr}`` -> ``lr``)."""
    seen = {path}
    while True:
        parent_path, _, leaf = path.rpartition(".")
        try:
            parent = OmegaConf.select(cfg, parent_path) if parent_path else cfg
            node = parent._get_node(leaf) if isinstance(parent, DictConfig) else None
            raw = node._value() if node is not None else None
        except Exception:  # noqa: BLE001  (an unresolvable parent: keep the path as given)
            return path
        match = _INTERPOLATION.match(raw) if isinstance(raw, str) else None
        if match is None or match.group(1) in seen:
            return path
        path = match.group(1)
        seen.add(path)


def _checks(cfg: DictConfig) -> Checks:
    """The range checker on a composed config: its resolved container, messages naming :func:`short_key`."""
    try:
        data = OmegaConf.to_container(cfg, resolve=True)
    except Exception as err:  # an interpolation that does not resolve (e.g. hop=${nope})
        from omegaconf.errors import OmegaConfBaseException

        if isinstance(err, OmegaConfBaseException):
            raise ValueError(f"{err.full_key or 'config'}: {str(err.msg).splitlines()[0]}") from None
        raise
    return Checks(data, lambda path: short_key(cfg, path), source=cfg, log=log)


def _check_knobs(c: Checks, *, train: bool) -> None:
    """The paper's short top-level keys (PaperKnobs)."""
    c.number("hop", lo=0, integer=True)
    for name in ("users", "antennas", "ris_elements"):
        c.number(name, lo=1, integer=True)
    c.number("tx_power_w", lo=0, lo_open=True)
    check_physical(c, "tx_power_w", hi=TX_POWER_MAX_W, requirement=TX_POWER_TEXT)
    c.number("rician_k", lo=0, inf=True)
    c.number("distance", lo=0, lo_open=True)
    c.number("subcarriers", lo=1, integer=True)
    check_ris_hardware_knobs(c)
    lr = c.number("lr", lo=0, lo_open=True)
    if train and lr is not None and lr > 1:
        c.warn("lr", f"{lr:g} > 1 is an unusually large learning rate (training will likely diverge)")
    c.seed("seed")
    check_csi(c)
    if train:
        _check_norm_stats_path(c)


def _check_norm_stats_path(c: Checks) -> None:
    """``env.norm_stats_path``: a .pt file, new ones only in an existing directory (no directory is ever made
    for it), refused here before the run dir exists (:func:`ris_thz.envs.transforms.norm_stats_path_problem`)."""
    from .envs.transforms import norm_stats_path_problem

    path = c.value("env.norm_stats_path")
    problem = norm_stats_path_problem(path) if isinstance(path, str) else None
    if problem:
        raise ValueError(f"env.norm_stats_path: {problem}, got {path!r}")


WIDEBAND_SOLVER_OPTIONS = {  # evaluate's solver_options per wideband scheme (ris_thz.evaluation.wideband)
    "wb_center": ("precoder", "wmmse_iters"), "wb_ttd": ("wmmse_iters",),
    "wb_wideband": ("precoder", "wideband_iters", "wmmse_iters", "extra_starts"), "random": ("tries", "precoder"),
}


def _wideband_subcarriers(c: Checks) -> int:
    """S of the composed config (``scenario.subcarriers``, else the short key), 1 when absent."""
    for path in ("scenario.subcarriers", "subcarriers"):
        value = c.value(path)
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    return 1


def _check_wideband_apps(c: Checks, *, train: bool, policy_schemes: tuple[str, ...] = ()) -> bool:
    """What train / evaluate support with wideband channels (``subcarriers`` S > 1); returns whether
    the config is wideband. Train: an agent in ``env.action_mode=phases`` (``agent=sumrate`` with any network,
    ``agent=ddpg`` / ``td3``) on the wideband env (:class:`ris_thz.envs.RISEnv`: random init, full observation,
    no residual, perfect CSI), evaluated beside the wideband schemes. Evaluate: the schemes of
    :data:`ris_thz.beamforming.wideband.WIDEBAND_SCHEMES` and the trained policy, perfect CSI. Anything else is
    refused with one line naming the key and the allowed values."""
    from .beamforming.wideband import WIDEBAND_SCHEMES

    S = _wideband_subcarriers(c)
    if S <= 1:
        return False
    key = "subcarriers" if c.value("subcarriers") == S else c.key("scenario.subcarriers")
    if c.value("scenario.kind") == "iid":
        raise ValueError(f"{key}: subcarriers > 1 needs a geometric scenario (scenario.kind=geometric), got "
                         "scenario.kind='iid'")
    nmse = c.value("csi.nmse")
    if isinstance(nmse, (int, float)) and nmse > 0:
        raise ValueError(f"{c.key('csi.nmse')}: with {key}={S} (wideband) only perfect CSI (0) is supported, "
                         f"got {nmse!r}")
    allowed = list(WIDEBAND_SCHEMES) + list(policy_schemes)
    path = "eval_schemes" if train else "schemes"
    schemes = c.value(path)
    bad = [x for x in (schemes if isinstance(schemes, list) else []) if x not in allowed]
    if bad and not train:
        raise ValueError(f"{path}: {bad} have no wideband meaning with {key}={S}; use a subset of {allowed}")
    if not train:
        for scheme, options in (c.value("solver_options") or {}).items():
            accepted = WIDEBAND_SOLVER_OPTIONS.get(scheme)
            if scheme == "ao":  # the centre AO of the designs
                from .beamforming.base import solver_options as options_of

                accepted = tuple(options_of("ao"))
            if accepted is None:
                raise ValueError(f"solver_options.{scheme}: no options with {key}={S}; accepted: "
                                 f"{sorted(WIDEBAND_SOLVER_OPTIONS) + ['ao']}")
            unknown = sorted(set(options or {}) - set(accepted))
            if unknown:
                raise ValueError(f"solver_options.{scheme}: unknown option(s) {unknown}; accepted: {sorted(accepted)}")
        return True
    env_keys = agent_env_keys(c.cfg)
    if env_keys["action_mode"] != "phases":
        raise ValueError(f"env.action_mode: with {key}={S} (wideband) only env.action_mode=phases is supported "
                         f"(e.g. agent=sumrate or agent=ddpg), got {env_keys['action_mode']!r}")
    init = c.value("init")
    init = c.value("env.init") if init in (None, ABSENT) else init
    for env_key, value, ok in (("env.init", init, "random"), ("env.observation", c.value("env.observation"), "full"),
                               ("env.residual", c.value("env.residual"), False)):
        if value is not ABSENT and value != ok:
            raise ValueError(f"{env_key}: with {key}={S} (wideband) only {env_key}={str(ok).lower()} is supported, "
                             f"got {value!r}")
    if bad:  # the held-out summary skips them (summary.json's skipped_schemes says why)
        c.warn(path, f"{bad} have no wideband meaning with {key}={S} and are skipped; wideband schemes: {allowed}")
    return True


def _check_schemes(c: Checks, path: str, *, extra: tuple[str, ...] = ()) -> list[str]:
    from .beamforming.base import available_solvers

    schemes = c.value(path)
    if schemes is ABSENT or schemes is None:
        return []
    known = set(available_solvers()) | set(extra)
    unknown = [s for s in schemes if s not in known]
    if unknown:
        raise ValueError(f"{path}: unknown scheme(s) {unknown}; known: {', '.join(sorted(known))}")
    return list(schemes)


def validate_train_config(cfg: DictConfig) -> None:
    """Every numeric field of a composed training config checked for NaN / inf and range (ValueError naming the
    key the user typed and the allowed range), warnings for suspicious but legal values. Called by
    :func:`effective_config`, so before a run writes anything."""
    c = _checks(cfg)
    _check_knobs(c, train=True)
    check_scenario(c)
    c.number("num_envs", lo=1, integer=True, none=True)
    check_network_distances(cfg.scenario, "distance_range", cfg.get("distance_range"))
    _check_distance_range(c)
    _check_users_range(c)
    c.fields(BudgetConfig, "budget")  # the ranges on the budget's fields
    c.number("logger.log_interval", lo=1, integer=True)
    c.fields(EnvConfig, "env")  # the ranges on the env's fields
    check_agent(c)
    check_network(c)
    if not _check_wideband_apps(c, train=True):
        _check_schemes(c, "eval_schemes")
    objective = c.value("objective")
    if objective is not ABSENT and objective not in OBJECTIVES:
        raise ValueError(f"objective: expected one of {list(OBJECTIVES)}, got {objective!r}")


def check_objective(cfg: DictConfig) -> str:
    """The train app's ``objective``, refused up front (one line naming the key) when the run's summary will not
    hold it: a ratio needs a classical scheme in ``eval_schemes``, ``policy_plus_ao`` the summary's AO refinement
    of the single action. The app's check, not :func:`validate_train_config`'s: library runs (the figures'
    ``eval_schemes=[]``) return no objective."""
    c = _checks(cfg)
    value = c.value("objective")
    value = "ratio" if value is ABSENT else value  # a checkpoint's config from before the key
    if value not in OBJECTIVES:
        raise ValueError(f"objective: expected one of {list(OBJECTIVES)}, got {value!r}")
    if value in ("ratio", "policy_plus_ao") and not c.value("eval_schemes"):
        raise ValueError(f"objective: {value} is a ratio to the best classical scheme of eval_schemes, which is "
                         "empty; list one (e.g. eval_schemes=[ao]) or use objective=rate")
    if value == "policy_plus_ao":
        iters, solver = c.value("budget.eval_polish_iters"), c.value("budget.eval_polish_solver")
        hops, wideband = c.value("scenario.num_hops"), _wideband_subcarriers(c) > 1
        if wideband or not iters or solver != "ao" or not hops:
            raise ValueError("objective: policy_plus_ao needs the AO refinement of the policy's action in the "
                             "summary: budget.eval_polish_iters > 0, budget.eval_polish_solver=ao, hop >= 1 and "
                             f"subcarriers=1; got budget.eval_polish_iters={iters!r}, "
                             f"budget.eval_polish_solver={solver!r}, hop={hops!r}"
                             + (" with wideband subcarriers" if wideband else ""))
    return str(value)


def _check_distance_range(c: Checks) -> None:
    """``distance_range``: null or [lo, hi] with 0 < lo <= hi finite (m); heldout training only."""
    value = c.value("distance_range")
    if value is ABSENT or value is None:
        return
    ok = (isinstance(value, list) and len(value) == 2
          and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value)
          and 0 < value[0] <= value[1])
    if not ok:
        c.fail("distance_range", "null or [lo, hi] with 0 < lo <= hi finite numbers (m)", value)
    lo, why = min_distance_m(c)
    if c.value("scenario.kind") != "iid" and value[0] < lo:
        c.fail("distance_range", f"null or [lo, hi] with lo >= {lo:g} ({why})", value)
    if c.value("mode") == "online":
        c.fail("distance_range", "null with mode=online (the pool is fixed at `distance`)", value)


def _check_users_range(c: Checks) -> None:
    """``users_range``: null or [lo, hi] integers, 1 <= lo <= hi; the equivariant GNN learner, heldout only."""
    value = c.value("users_range")
    if value is ABSENT or value is None:
        return
    ok = (isinstance(value, list) and len(value) == 2
          and all(isinstance(v, int) and not isinstance(v, bool) for v in value) and 1 <= value[0] <= value[1])
    if not ok:
        c.fail("users_range", "null or [lo, hi] with integers 1 <= lo <= hi", value)
    gnn = c.value("network.kind") == "gnn" and c.value("network.arch") in ("gnn", ABSENT)
    if c.value("agent.algorithm") != "sumrate" or not gnn or c.value("mode") == "online":
        c.fail("users_range", "null unless agent=sumrate network=gnn mode=heldout (the one policy that runs at any "
               "K)", value)


def validate_evaluate_config(cfg: DictConfig, policy_schemes: tuple[str, ...] = ()) -> None:
    """The evaluate app's config: sizes, seed, channel counts, distances, scenario, scheme names and solver
    options (ValueError naming the key), before anything is written."""
    from .beamforming.base import solver_options as options_of

    c = _checks(cfg)
    _check_knobs(c, train=False)
    check_scenario(c)
    c.number("num_channels", lo=1, integer=True)
    c.number("batch_size", lo=1, integer=True)
    distances = c.value("distances")
    for d in distances if isinstance(distances, list) else []:
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not math.isfinite(d) or d <= 0:
            raise ValueError(f"distances: every distance must be a finite number > 0 (m), got {d!r}")
    check_network_distances(cfg.scenario, "distances", distances)
    if c.value("scenario.kind") != "iid":
        lo, why = min_distance_m(c)
        for d in distances if isinstance(distances, list) else []:
            if d < lo:
                raise ValueError(f"distances: every distance must be a finite number >= {lo:g} ({why}), got {d!r}")
    if _check_wideband_apps(c, train=False, policy_schemes=policy_schemes):
        if not c.value("schemes"):
            raise ValueError("schemes: give at least one scheme, e.g. schemes=[zf_wf,wb_center]")
        return
    schemes = _check_schemes(c, "schemes", extra=policy_schemes)
    if not schemes:
        raise ValueError("schemes: give at least one scheme, e.g. schemes=[zf_no_ris,ao]")
    for scheme, options in (c.value("solver_options") or {}).items():
        if scheme not in schemes:
            raise ValueError(f"solver_options.{scheme}: {scheme!r} is not in schemes={schemes}")
        if scheme in policy_schemes:
            raise ValueError(f"solver_options.{scheme}: the trained policy takes no solver options")
        if not isinstance(options, dict):
            raise ValueError(f"solver_options.{scheme}: expected a mapping of options, got {options!r}")
        unknown = sorted(set(options) - set(options_of(scheme)))
        if unknown:
            raise ValueError(f"solver_options.{scheme}: unknown option(s) {unknown}; accepted: "
                             f"{sorted(options_of(scheme))}")
