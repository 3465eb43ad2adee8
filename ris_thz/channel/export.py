"""Export app: the channels of any scenario into a channel-set file (:mod:`ris_thz.channel.io`).

    python -m ris_thz.channel.export scenario=paper_aperture hop=2 users=4 num_channels=64 out=runs/sets/s2.npz
    python -m ris_thz.evaluate scenario=file scenario.path=runs/sets/s2.npz scenario.channel_set.heldout_fraction=1 \\
        num_channels=64 "schemes=[zf_wf,ao]"           # evaluate on the file: the numbers of the scenario itself

The realisations written are evaluate's held-out set at ``seed`` (default 1234, evaluate's default), drawn by
:func:`ris_thz.evaluation.heldout_channels`; so ``evaluate scenario=file`` with the whole file held out
(``scenario.channel_set.heldout_fraction=1``) reproduces ``evaluate`` on the scenario at that seed exactly.
Geometric scenarios also write the BS antenna, RIS element and user positions and the RIS normals; the
provenance holds the resolved scenario, the seed, the commit and the package versions. Narrowband only
(``subcarriers=1``). Errors are one line naming the key, exit code 2; an existing ``out`` is refused unless
``overwrite=true``.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig

from ..config import CONF_DIR, PaperKnobs, known_keys, resolve_device
from ..evaluation import heldout_channels
from ..rundir import EXIT_BAD_INPUT, git_commit, hydra_cli, one_line, safe_print, versions
from .config import ScenarioConfig, as_scenario_config
from .geometry import scenario_layout
from .io import save_channel_set
from .scenario import tx_power_w, validate_scenario


@dataclass
class ExportConfig(PaperKnobs):
    scenario: ScenarioConfig = MISSING
    num_channels: int = 256  # realisations written (evaluate's held-out set at seed)
    out: Optional[str] = None  # the channel-set file to write (.npz)
    overwrite: bool = False  # true: replace an existing out


ConfigStore.instance().store(name="export_schema", node=ExportConfig)


def export(cfg: DictConfig) -> Path:
    """Write ``cfg.num_channels`` held-out realisations of ``cfg.scenario`` (seed ``cfg.seed``) to ``cfg.out``."""
    scenario = as_scenario_config(cfg.scenario)
    try:
        validate_scenario(scenario)
    except ValueError as err:
        raise ValueError(f"scenario.{err}") from None
    n = cfg.num_channels
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"num_channels: must be an integer >= 1, got {n!r}")
    if int(scenario.subcarriers) != 1:
        raise ValueError(f"subcarriers: channel-set files hold narrowband sets (subcarriers=1), got "
                         f"{scenario.subcarriers}")
    if not cfg.out:
        raise ValueError("out: the channel-set file to write is required, e.g. out=runs/channels/set.npz")
    out = Path(cfg.out)
    if out.exists() and not cfg.overwrite:
        raise ValueError(f"out: {out} exists; pass overwrite=true to replace it")
    device = resolve_device(cfg.device)
    channels = heldout_channels(scenario, n, int(cfg.seed), device).to("cpu")
    positions = {}
    if scenario.kind == "geometric":
        layout = scenario_layout(scenario)
        positions["bs_positions_m"] = layout.bs_elements(int(scenario.antennas))
        for i in range(int(scenario.num_hops)):
            positions[f"ris_positions_m_{i + 1}"] = layout.ris_elements(i)
        positions["ris_normals"] = layout.ris_normals
        if "user_positions_m" in channels.meta:
            positions["user_positions_m"] = channels.meta["user_positions_m"]
    provenance = {"source": "ris_thz.channel.export", "scenario": dataclasses.asdict(scenario), "seed": int(cfg.seed),
                  "tx_power_w": tx_power_w(scenario), "git_commit": git_commit(), "versions": versions()}
    if "provenance" in channels.meta:  # a file re-exported: keep where it came from
        provenance["from"] = channels.meta["provenance"]
    save_channel_set(out, channels, carrier_hz=float(scenario.frequency_hz), bandwidth_hz=float(scenario.bandwidth_hz),
                     provenance=provenance, positions=positions)
    safe_print(f"channel set: {out} ({n} realisations, K={channels.num_users}, M={channels.num_antennas}, "
               f"N={channels.ris_elements}, {channels.dtype})")
    return out


@hydra.main(version_base=None, config_path=CONF_DIR, config_name="export")
def hydra_main(cfg: DictConfig) -> None:
    # no run dir of its own (the one file is `out`), so not rundir.clean_errors (it removes a rejected run's dir)
    try:
        export(cfg)
    except ValueError as err:
        print(f"error: {one_line(str(err))}", file=sys.stderr)
        raise SystemExit(EXIT_BAD_INPUT) from None


main = hydra_cli(hydra_main, known_keys)  # Hydra's own errors as one line, exit code 2


if __name__ == "__main__":
    main()
