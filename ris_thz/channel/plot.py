"""Top view of a scenario: BS, RISs (with their facing), one drop of users and the hop chain.

CLI: ``python -m ris_thz.channel.plot [--scenario paper_ends] [--hop 2] [--users 4] [--distance 10]
[--placement chain|random_disk|ends] [--seed 0] [--out runs/scenario.png]``; from code: :func:`plot_scenario`.
``--scenario`` starts from a preset of ``conf/scenario/`` (``paper_ends``, ``paper_calibrated`` ...); the other
flags override it.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import torch

from .config import ScenarioConfig
from .geometry import draw_user_positions, scenario_layout
from .random import make_generator


def plot_scenario(cfg, path, seed: int = 0, title: str | None = None) -> Path:
    """Save a top-view PNG (x-y plane, metres) of ``cfg``'s layout and one user drop to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    layout = scenario_layout(cfg)
    users = draw_user_positions(cfg, layout, 1, make_generator(seed))[0]
    fig, ax = plt.subplots(figsize=(6.5, 5))
    chain = torch.cat([layout.bs_position[None], layout.ris_centres, layout.user_centre[None]])
    ax.plot(chain[:, 0], chain[:, 1], "--", color="0.6", lw=1, label="hop chain", zorder=1)
    ax.plot([0, layout.user_centre[0]], [0, 0], ":", color="tab:red", lw=1, label="direct link", zorder=1)
    ax.scatter([0], [0], marker="^", s=120, color="tab:blue", label=f"BS (M={cfg.antennas} ULA)", zorder=3)
    if cfg.num_hops:
        c, n = layout.ris_centres, layout.ris_normals
        rows, cols = layout.ris_shapes[0]
        ax.scatter(c[:, 0], c[:, 1], marker="s", s=80, color="tab:green",
                   label=f"RIS ({rows}x{cols}, {cfg.element_model})", zorder=3)
        span = float((torch.cat([chain, users]) - layout.bs_position).abs().max())
        arrow = 0.08 * max(span, 1.0)  # normal arrows scaled to the drawing
        ax.quiver(c[:, 0], c[:, 1], n[:, 0], n[:, 1], color="tab:green", angles="xy", scale_units="xy",
                  scale=1 / arrow, width=0.004, zorder=2)
        for i, (x, y) in enumerate(c[:, :2].tolist()):
            ax.annotate(f"RIS {i + 1}", (x, y), textcoords="offset points", xytext=(6, 6), fontsize=8)
    ax.scatter(users[:, 0], users[:, 1], marker="o", s=20, color="tab:orange", label=f"users (K={cfg.users})", zorder=3)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    extra = f", ends offset {cfg.ends_offset_m:g} m" if cfg.placement == "ends" else ""
    extra += f", extra loss {cfg.extra_loss_db:g} dB" if cfg.extra_loss_db else ""
    ax.set_title(title or f"{cfg.name}: I={cfg.num_hops}, d={cfg.distance_m:g} m, {cfg.placement}{extra}, "
                 f"f={cfg.frequency_hz / 1e9:g} GHz", fontsize=9)
    return save_figure(fig, path)


def save_figure(fig, path) -> Path:
    """Tight layout, PNG at 120 dpi (parent dirs created), then free the figure."""
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def load_preset(name: str, **root) -> ScenarioConfig:
    """``conf/scenario/<name>.yaml`` with its ``defaults`` chain (``paper_calibrated`` -> ``paper_ends`` ->
    ``paper``), its ``${hop}``-style keys taken from ``root`` (hop, users, antennas, ris_elements, tx_power_w,
    rician_k, distance; figures defaults otherwise) and any ScenarioConfig field in ``root`` set directly."""
    from omegaconf import OmegaConf

    from ..rundir import conf_dir
    from .config import as_scenario_config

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
    from .geometry import PLACEMENTS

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
    from .scenario import validate_scenario

    validate_scenario(cfg)
    path = plot_scenario(cfg, args.out, seed=args.seed)
    print(path)
    return path


if __name__ == "__main__":
    main()
