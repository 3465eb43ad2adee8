"""Every experiment config composes (all scales), the multirun grid matches, bad names give clear errors."""

import pytest
from omegaconf import OmegaConf

from ris_thz.experiments.config import SCALES
from ris_thz.experiments.runner import compose, compose_figure, tasks, train_config
from ris_thz.experiments.report import ASSESSORS
from ris_thz.experiments.suite import known_figures, select

PAPER_FIGURES = known_figures()  # discovered from conf/experiment/fig_*.yaml


def test_the_six_figures_exist_and_each_has_an_assessor():
    assert len(PAPER_FIGURES) == 10  # the paper's six, fig_hardware, fig_wideband, fig_raytraced and fig_routing
    assert sorted(ASSESSORS) == PAPER_FIGURES  # every figure's claims are judged in REPORT.md


@pytest.mark.parametrize("name", PAPER_FIGURES)
def test_experiment_composes_at_every_scale(name):
    for scale in SCALES:
        cfg = compose_figure(name, scale)
        assert cfg.figure.name == name and cfg.budget.name == scale
        assert cfg.figure.panels and all(p.curves for p in cfg.figure.panels)
        if cfg.figure.get("kind") == "distance":  # its DRL curves: held-out policies trained inside the grid
            fig = cfg.figure
            drl = [c for p in fig.panels for c in p.curves if c.label.startswith("DRL")]
            assert drl and all(c.method == "policy" for c in drl), (name, scale)
            assert float(fig.policy.distance) in [float(d) for d in fig.distances], (name, scale)
            assert scale in fig.policy.scales
    # the multirun form sweeps figure.part over exactly the (panel, curve) grid
    raw = OmegaConf.load(f"conf/experiment/{name}.yaml")
    sweep = raw.hydra.sweeper.params["figure.part"]
    assert sweep == f"range(0,{len(tasks(cfg.figure))})"


def test_figure_config_becomes_a_train_config():
    cfg = compose(["+experiment=fig_comparison", "users=4", "hop=1"])
    tc = train_config(cfg, {"distance": 3.0, "mode": "online"})
    assert "figure" not in tc
    assert OmegaConf.to_object(tc.scenario).distance_m == 3.0  # interpolation ${distance} kept
    assert tc.scenario.num_hops == 1 and tc.scenario.ris_elements == 128


def test_unknown_figure_lists_the_known_ones():
    with pytest.raises(ValueError, match="known figures: .*fig_comparison"):
        select(["fig_nope"])
    assert select(["fig_lr", "fig_cdf"]) == ["fig_cdf", "fig_lr"]
