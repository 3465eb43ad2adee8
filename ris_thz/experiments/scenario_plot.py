"""Top view of a scenario from the command line: BS, RISs (with their facing), one drop of users and the hop chain.

CLI: ``python -m ris_thz.experiments.scenario_plot [--scenario paper_ends] [--hop 2] [--users 4] [--distance 10]
[--placement chain|random_disk|ends] [--seed 0] [--out runs/scenario.png]`` (``make scenario-plot``).
``--scenario`` starts from a preset of ``conf/scenario/`` (``paper_ends``, ``paper_calibrated`` ...); the other
flags override it. The drawing itself is :func:`ris_thz.channel.plot.plot_scenario`.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from ..channel.config import ScenarioConfig
from ..channel.plot import plot_scenario


def load_preset(name: str, **root) -> ScenarioConfig:
    """``conf/scenario/<name>.yaml`` with its ``defaults`` chain (``paper_calibrated`` -> ``paper_ends`` ->
    ``paper``), its ``${hop}``-style keys taken from ``root`` (hop, users, antennas, ris_elements, tx_power_w,
    rician_k, distance; figures defaults otherwise) and any ScenarioConfig field in ``root`` set directly."""
    from omegaconf import OmegaConf

    from ..channel.config import as_scenario_config
    from ..rundir import conf_dir

    conf = conf_dir() / "scenario"
    knobs = dict(hop=2, users=4, antennas=8, ris_elements=64, tx_power_w=10.0, rician_k=1.0, distance=10.0)
    fields = {f.name for f in dataclasses.fields(ScenarioConfig)}
    changes = {k: v for k, v in root.items() if k in fields}
    knobs.update({k: v for k, v in root.items() if k not in fields})

    def chain(preset: str):
        node = OmegaConf.load(conf / f"{preset}.yaml")
        defaults = node.pop("defaults", [])
        parents = [d for d in defaults if d != "_self_"]
        return OmegaConf.merge(*[chain(p) for p in parents], node) if parents else node

    merged = OmegaConf.merge(OmegaConf.create(knobs), {"scenario": chain(name)})
    return as_scenario_config(OmegaConf.to_container(merged, resolve=True)["scenario"], **changes)


def main(argv=None) -> Path:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    from ..channel.geometry import PLACEMENTS

    parser.add_argument("--scenario", default=None, help="a conf/scenario preset to start from (e.g. paper_ends)")
    parser.add_argument("--hop", type=int, default=2, help="number of RIS hops I")
    parser.add_argument("--users", type=int, default=4, help="number of users K")
    parser.add_argument("--distance", type=float, default=10.0, help="BS -> user-centre distance [m]")
    parser.add_argument("--placement", choices=list(PLACEMENTS), default=None, help="default: chain / the preset's")
    parser.add_argument("--ends-offset", type=float, default=None, help="placement=ends: RIS offset behind BS/users [m]")
    parser.add_argument("--element-model", choices=["isotropic", "aperture", "cos_q"], default=None)
    parser.add_argument("--seed", type=int, default=0, help="user drop (and random_disk layout) seed")
    parser.add_argument("--out", default="runs/scenario.png", help="PNG path")
    args = parser.parse_args(argv)
    changes = {k: v for k, v in dict(placement=args.placement, element_model=args.element_model,
                                     ends_offset_m=args.ends_offset).items() if v is not None}
    sizes = dict(num_hops=args.hop, users=args.users, distance_m=args.distance, layout_seed=args.seed)
    if args.scenario:
        cfg = load_preset(args.scenario, hop=args.hop, users=args.users, distance=args.distance, **changes)
        cfg = dataclasses.replace(cfg, layout_seed=args.seed)
    else:
        cfg = ScenarioConfig(**sizes, **{"placement": "chain", "element_model": "isotropic", **changes})
    from ..channel.scenario import validate_scenario

    validate_scenario(cfg)
    path = plot_scenario(cfg, args.out, seed=args.seed)
    print(path)
    return path


if __name__ == "__main__":
    main()
