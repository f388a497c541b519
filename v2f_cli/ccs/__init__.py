"""The CCS engine: pruning, corner weights, the optimistic bound, AOLS and metrics.

Pure numpy/scipy (no torch), so it is fast to import and to test. Values are
maximised; the learner passes them already normalised per objective.
"""

from v2f_cli.ccs.aols import AOLS, Explored, Member
from v2f_cli.ccs.bound import improvements, optimistic_bound, relative_improvement
from v2f_cli.ccs.corners import Corners, corner_weights, scalarised_max
from v2f_cli.ccs.metrics import (
    cardinality,
    eum_weights,
    expected_utility,
    hypervolume,
    max_utility_loss,
    sparsity,
)
from v2f_cli.ccs.prune import ccs, ccs_indices
from v2f_cli.ccs.region import Region, dominance_region, extreme_weights

__all__ = [
    "AOLS",
    "Corners",
    "Explored",
    "Member",
    "Region",
    "cardinality",
    "ccs",
    "ccs_indices",
    "corner_weights",
    "dominance_region",
    "eum_weights",
    "expected_utility",
    "extreme_weights",
    "hypervolume",
    "improvements",
    "max_utility_loss",
    "optimistic_bound",
    "relative_improvement",
    "scalarised_max",
    "sparsity",
]
