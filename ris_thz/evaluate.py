"""Evaluation app: every scheme on the same seeded held-out channel set (Hydra entry point).

    python -m ris_thz.evaluate scenario=paper hop=1 users=4 schemes=[zf_no_ris,method2,ao,rcg] num_channels=256
    python -m ris_thz.evaluate distances=[2,5,10,15,20]          # a distance sweep in one run
    python -m ris_thz.evaluate schemes=[zf_wf,ddpg] checkpoint=runs/<date>/<run>   # a trained policy beside them

``csi_nmse=0.01 csi.model=gaussian|cascaded``: every scheme (and the policy) designs on the BS's estimate of the
channels and is scored on the true ones (:mod:`ris_thz.channel.csi`); rows and summary name the setting.

Writes ``results.csv`` (one row per scheme x channel x distance) and ``summary.json`` (per scheme and distance:
mean / std / 95 % CI of sum rate and throughput, mean solve time) into the run dir, and prints a table.
``ddpg`` (or ``policy``) is the trained policy of ``checkpoint=`` (any agent), labelled ``<algorithm>_heldout``.

Wideband (``subcarriers=S`` > 1): the held-out set is the S-subcarrier band of
:func:`ris_thz.evaluation.wideband.wideband_heldout`; every ``sum_rate`` is the band rate (1 / S) sum_s C_s of a
frequency-flat RIS and the schemes are ``zf_wf`` (theta = 1), ``wb_center`` / ``wb_wideband`` / ``wb_ttd``
(:func:`ris_thz.beamforming.wideband.solve_wideband`), ``random`` (``solver_options.random.tries``, default 200)
and the policy (its action in the wideband env); summary.json says ``"wideband": {"subcarriers": S, ...}``.

Every input is checked before anything is written (:func:`ris_thz.config.validate_evaluate_config`, and the
checkpoint is read with ``torch.load(weights_only=True)``); errors are one line ``error: <key>: ...``, exit code 2.
A scheme listed twice is refused; so is a run whose estimated memory (:mod:`ris_thz.preflight`: the channel set
is generated at once, ``batch_size`` bounds the solvers only) exceeds the machine's, naming the dominating key.
An ``out_dir`` holding results or a run is refused unless ``overwrite=true`` (:func:`ris_thz.rundir.claim_run_dir`).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import hydra
from omegaconf import DictConfig, OmegaConf

from .channel import tx_power_w
from .channel.config import as_scenario_config
from .channel.csi import csi_label, estimate_or_none
from .config import CONF_DIR, known_keys, resolve_device, validate_evaluate_config
from .evaluation import format_table, heldout_channels, run_schemes, summarize, write_results_csv
from .preflight import check_evaluate_memory
from .rundir import (claim_run_dir, clean_errors, hydra_cli, hydra_run_dir, prepare_run_dir, safe_print,
                     write_json_atomic)

POLICY_SCHEMES = ("ddpg", "policy")  # scheme names that mean "the checkpoint's trained policy"


def evaluate(cfg: DictConfig, out_dir: str | Path) -> dict:
    """Run the evaluation described by an :class:`~ris_thz.config.EvaluateConfig` into ``out_dir``."""
    validate_evaluate_config(cfg, POLICY_SCHEMES)
    check_unique_schemes(list(cfg.schemes))
    device = resolve_device(cfg.device)
    check_evaluate_memory(cfg)  # pre-flight: the channel set is generated at once; refused with the key
    label = None  # the policy's scheme name, <algorithm>_heldout; None: no policy scheme
    if any(s in POLICY_SCHEMES for s in cfg.schemes):  # a missing, unsafe or mismatched checkpoint fails here
        state = checkpoint_state(cfg.checkpoint)
        check_trained_sizes(state, cfg)
        warn_scenario_shift(state, cfg)
        label = f"{state['config']['agent'].get('algorithm', 'ddpg')}_heldout"
    out = prepare_run_dir(out_dir, cfg)
    base = as_scenario_config(cfg.scenario)
    solver_options = OmegaConf.to_container(cfg.solver_options, resolve=True) if cfg.solver_options else {}
    classical = [s for s in cfg.schemes if s not in POLICY_SCHEMES]
    rows: list[dict] = []
    load_ms: list[float] = []  # the policy's checkpoint load + env build, per distance
    for d in list(cfg.distances) or [base.distance_m]:
        scenario = as_scenario_config(base, distance_m=float(d))
        if int(scenario.subcarriers) > 1:  # wideband: band rates of the wideband schemes (module doc)
            rows += wideband_rows(cfg, scenario, float(d), device, classical, solver_options, label)
            continue
        channels = heldout_channels(scenario, cfg.num_channels, cfg.seed, device)
        # imperfect CSI: one estimate of the set (its own seeded stream) that every scheme and the policy design on
        estimates = estimate_or_none(channels, cfg.csi, cfg.seed)
        rows += run_schemes(channels, classical, power=tx_power_w(scenario), bandwidth_hz=scenario.bandwidth_hz,
                            solver_options=solver_options, seed=cfg.seed, distance_m=float(d),
                            batch_size=cfg.batch_size, estimates=estimates, csi=cfg.csi)
        if label is not None:  # the run's own refine steps and evaluation noise (module doc)
            from .training.policy import policy_rows

            rows += policy_rows(cfg.checkpoint, channels, label=label, bandwidth_hz=scenario.bandwidth_hz,
                                distance_m=float(d), estimates=estimates, csi=cfg.csi, load_ms=load_ms)
    summary = summarize(rows)
    write_results_csv(out / "results.csv", rows)
    extra = {}
    if load_ms:
        extra["policy_load_ms"] = sum(load_ms) / len(load_ms)
    if int(base.subcarriers) > 1:
        extra["wideband"] = {"subcarriers": int(base.subcarriers), "rate": WIDEBAND_RATE}
    write_json_atomic(out / "summary.json", {"summary": summary, "num_channels": cfg.num_channels,
                                             "seed": cfg.seed, "scenario": dataclasses.asdict(base),
                                             "csi": csi_label(cfg.csi), **extra})
    safe_print(format_table(summary))
    if "policy_load_ms" in extra:
        print(f"policy: solve_time_ms is its inference per channel; checkpoint load + env build "
              f"{extra['policy_load_ms']:.0f} ms once per distance, not counted")
    if "wideband" in extra:
        safe_print(f"wideband: {base.subcarriers} subcarriers; every sum rate is the {WIDEBAND_RATE}")
    safe_print(f"\nresults: {out / 'results.csv'}\nsummary: {out / 'summary.json'}")
    return {"summary": summary, "rows": rows, "out_dir": str(out)}


WIDEBAND_RATE = ("band mean (1/S) sum_s C_s in bit/s/Hz over the OFDM subcarriers, frequency-flat RIS; "
                 "throughput = bandwidth x band mean")


def wideband_rows(cfg: DictConfig, scenario, distance_m: float, device, classical: list[str],
                  solver_options: dict, label: str | None) -> list[dict]:
    """Rows of the wideband schemes and the policy (scheme ``label``; None: none) at one distance (perfect
    CSI; band rates)."""
    from .evaluation.wideband import run_wideband_schemes, wideband_heldout

    band, centre = wideband_heldout(scenario, cfg.num_channels, cfg.seed, device)
    rows = run_wideband_schemes(band, centre, classical, power=tx_power_w(scenario),
                                bandwidth_hz=scenario.bandwidth_hz, seed=cfg.seed, distance_m=distance_m,
                                solver_options=solver_options, ris_ttd=bool(scenario.ris_ttd))
    if label is not None:
        from .training.policy import policy_rows

        rows += policy_rows(cfg.checkpoint, band, label=label, bandwidth_hz=scenario.bandwidth_hz,
                            distance_m=distance_m)
    return rows


def check_unique_schemes(schemes: list[str]) -> None:
    """Every scheme once (a repeated one would write each channel twice into results.csv)."""
    twice = sorted({s for s in schemes if schemes.count(s) > 1})
    if twice:
        raise ValueError(f"schemes: {', '.join(twice)} listed more than once; give each scheme once")
    policy = [s for s in schemes if s in POLICY_SCHEMES]
    if len(policy) > 1:
        raise ValueError(f"schemes: {' and '.join(policy)} both name the trained policy of checkpoint=; give one")


def checkpoint_state(checkpoint: str | None) -> dict:
    """The state of ``checkpoint=`` (read with weights_only=True); ValueError naming ``checkpoint`` otherwise."""
    if not checkpoint:
        raise ValueError("checkpoint: the `ddpg` / `policy` scheme needs checkpoint=<training run dir or .pt file>")
    from .checkpoint import load_checkpoint

    state = load_checkpoint(checkpoint, key="checkpoint")
    if not isinstance(state.get("config"), dict) or not isinstance(state["config"].get("agent"), dict):
        raise ValueError(f"checkpoint: {checkpoint!r} has no training config (not a ris_thz.train checkpoint)")
    return state


def check_trained_sizes(state: dict, cfg: DictConfig) -> None:
    """The checkpoint's M, K, I, N_i against this evaluation's (ValueError naming the keys to pass)."""
    from .training.policy import any_users, check_policy_sizes, policy_sizes

    try:
        trained = policy_sizes(state["config"].get("scenario", {}))
    except (KeyError, TypeError, ValueError):
        return  # an older layout: the policy's load checks the channel sizes itself
    check_policy_sizes(trained, policy_sizes(cfg.scenario), any_k=any_users(state["config"]), key="checkpoint",
                       where="evaluation")


PROVENANCE_IGNORED = {"num_hops", "users", "antennas", "ris_elements", "distance_m"}  # sizes: refused; distance: swept


def _flat(node, prefix: str = "") -> dict:
    if not isinstance(node, dict):
        return {prefix: node}
    out = {}
    for key, value in node.items():
        out.update(_flat(value, f"{prefix}.{key}" if prefix else str(key)))
    return out


def warn_scenario_shift(state: dict, cfg: DictConfig) -> list[str]:
    """Checkpoint provenance: the scenario keys the policy was trained on that differ from this evaluation's
    (sizes are refused by :func:`check_trained_sizes`, distances are what evaluate sweeps). A warning, not a
    refusal: a policy under a scenario it did not see is a legitimate experiment, but it is said. The keys."""
    import sys

    trained = _flat(state.get("config", {}).get("scenario") or {})
    here = _flat(OmegaConf.to_container(cfg.scenario, resolve=True))
    differ = [k for k in sorted(set(trained) & set(here))
              if k.split(".")[0] not in PROVENANCE_IGNORED and trained[k] != here[k]]
    if differ:
        shown = ", ".join(f"scenario.{k}={trained[k]!r} (here {here[k]!r})" for k in differ[:4])
        more = f" and {len(differ) - 4} more" if len(differ) > 4 else ""
        print(f"warning: checkpoint: the policy was trained on another scenario: {shown}{more}; its rows are "
              "for a scenario it did not see", file=sys.stderr)
    return differ


@hydra.main(version_base=None, config_path=CONF_DIR, config_name="evaluate")
@clean_errors
def hydra_main(cfg: DictConfig) -> None:
    out_dir = cfg.out_dir or hydra_run_dir("runs/evaluate/latest")
    # one run per dir: a dir holding results (or a training run) is refused unless overwrite=true
    with claim_run_dir(out_dir, overwrite=bool(cfg.get("overwrite"))):
        evaluate(cfg, out_dir)


main = hydra_cli(hydra_main, known_keys)  # Hydra's own errors as one line, exit code 2


if __name__ == "__main__":
    main()
