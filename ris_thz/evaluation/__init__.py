"""Evaluation library (no Hydra apps here): every number a user reads is computed by these functions.

* :mod:`.heldout` -- the seeded held-out channel set and its one seed rule;
* :mod:`.schemes` -- classical schemes on a channel set -> per-channel rows -> per-scheme summaries;
* :mod:`.policy` -- running a policy in the env: best feasible action over T steps (:func:`run_policy`) and the
  single deterministic action, tracked by :class:`BestTracker`;
* :mod:`.summary` -- a trained policy beside the classical schemes and random search on the same channels,
  and the one-screen report.

Random search with T tries is the registered solver ``solve("random", channels, power=..., tries=T)``.
"""

from .heldout import heldout_channels, heldout_seed, heldout_set
from .policy import BestTracker, run_policy
from .schemes import RESULT_FIELDS, ci95, format_table, run_schemes, scheme_rows, summarize, write_results_csv

__all__ = [
    "BestTracker", "RESULT_FIELDS", "ci95", "format_table", "heldout_channels", "heldout_seed", "heldout_set",
    "run_policy", "run_schemes", "scheme_rows", "summarize", "write_results_csv",
]
