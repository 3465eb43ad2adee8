"""Training app: ``python -m ris_thz.train`` -- one training run of any registered agent (Hydra entry point).

    python -m ris_thz.train hop=2 users=32                      # the defaults of conf/train.yaml
    python -m ris_thz.train agent=ddpg_paper budget=smoke       # the paper's recipe (Table I)
    python -m ris_thz.train mode=online                         # optimise a fixed (evaluation) channel set
    python -m ris_thz.train resume=runs/2025-01-01/12-00-00_x   # continue a killed run
    python -m ris_thz.train -m hop=1,2 users=4,32 budget=smoke  # multirun (hydra/launcher=parallel for joblib)

Every run writes into its Hydra run dir ``runs/<date>/<time>_<overrides>/``: ``config.yaml`` and
``run_info.json``, ``metrics.csv`` (one row every ``logger.log_interval`` env steps), ``checkpoint.pt``
(atomic, every ``budget.checkpoint_interval`` env steps and at the end) and ``summary.json`` (evaluation).
The work is :func:`ris_thz.training.run` (modes, labels, resume: see there).
"""

from __future__ import annotations

import logging

import hydra
from omegaconf import DictConfig

from .config import CONF_DIR
from .rundir import clean_errors, hydra_run_dir
from .training import run

logging.getLogger("torchrl").setLevel(logging.WARNING)  # its per-buffer INFO lines break the progress bar

__all__ = ["main", "run"]


@hydra.main(version_base=None, config_path=CONF_DIR, config_name="train")
@clean_errors
def main(cfg: DictConfig) -> None:
    run(cfg, cfg.out_dir or hydra_run_dir())


if __name__ == "__main__":
    main()
