"""Top view of a scenario: BS, RISs (with their facing), one drop of users and the hop chain.

From code: :func:`plot_scenario` (a ScenarioConfig); the command line (``make scenario-plot``, a preset of
``conf/scenario/`` as the start) is :mod:`ris_thz.experiments.scenario_plot`.
"""

from __future__ import annotations

from pathlib import Path

import torch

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
