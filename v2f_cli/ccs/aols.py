"""AOLS: approximate optimistic linear support with explicit, serialisable state.

Paper Algorithm 1 (after Roijers et al. 2014/2015, optimistic linear support with an
approximate solver), as an object the learner drives one segment at a time:

    w = aols.next_weight()          # None once converged (marginal mode)
    v = train_and_measure(w)        # PPO under w, then the measured value vector
    if aols.add_solution(w, v, label={"snapshot": sid}):
        save_snapshot(sid)

State is S (the partial CCS, each member with an id and a caller label), the explored
weights (each with the value measured there), the region and the settings. Everything
else (corner weights, bounds, improvements, the marginal weight) is derived from that
state on demand and cached until the state changes, so ``to_dict``/``from_dict`` only
carry the state and a resumed run derives exactly what the original would have.

Two choices the design leaves open, made here:

* Convergence. The bound lets every explored w' rise to u' + epsilon, so the
  improvement at an explored weight is epsilon itself, never below it. ``converged``
  is therefore Delta_max <= epsilon (plus float rounding, 1e-9 of the value scale),
  not a strict "<", which would never hold. With epsilon = 0 it means Delta_max ~ 0.
* The solver is approximate (PPO for a few iterations), and it can fall short of what
  S already reaches at the weight it was trained under. Such a weight bounds the
  optimistic LP only up to that shortfall (:meth:`AOLS.solver_slack`), not up to
  epsilon: otherwise one good point that every later segment failed to beat makes
  every corner look explored and the improvement epsilon, and AOLS reports a complete
  CCS (measured on mo-halfcheetah: one member, Delta_r 0, dominated by plain PPO).
* S is the CCS over the whole simplex, not just the region: a member optimal only
  outside R_i is kept for the next phase. The region only restricts which weights are
  proposed (extremes, corners, the marginal weight).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydantic import BaseModel

from v2f_cli.ccs.bound import improvements, relative_improvement
from v2f_cli.ccs.corners import Corners, corner_weights, scalarised_max
from v2f_cli.ccs.prune import PRUNE_TOL, ccs_indices
from v2f_cli.ccs.region import Region, extreme_weights

MODES = ("marginal", "corner")
FORMAT = "v2f.aols/1"
#: Two weights closer than this (max-abs) are the same weight.
WEIGHT_TOL = 1e-9


@dataclass(frozen=True)
class Member:
    """One vector of S: a unique id (insertion order), its value and the caller's label."""

    id: int
    value: np.ndarray
    label: Any = None


@dataclass(frozen=True)
class Explored:
    """One solved weight: the weight, the value measured under it, and whether it entered S."""

    weight: np.ndarray
    value: np.ndarray
    label: Any = None
    entered: bool = False


@dataclass(frozen=True)
class _Derived:
    corners: Corners
    bounds: np.ndarray
    deltas: np.ndarray
    extremes_left: np.ndarray = field(repr=False)


class AolsMember(BaseModel):
    """One vector of S as the log records it (``label``: the caller's, JSON-able)."""

    id: int
    value: list[float]
    label: Any = None


class AolsSummary(BaseModel):
    """AOLS's state as the run log records it after every segment (``/ccs``).

    ``None`` in improvements, ``delta_max`` and ``delta_r`` means infinite: the
    optimistic bound is unbounded until every extreme weight has been explored.
    """

    members: list[AolsMember]
    corner_weights: list[list[float]]
    improvements: list[float | None]
    marginal_weight: list[float] | None
    delta_max: float | None
    delta_r: float | None
    converged: bool


def _finite_or_none(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


class AOLS:
    """Optimistic linear support over normalised value vectors (maximised).

    Args:
        n_objectives: I, at least 2.
        epsilon: solver slack in the bound and the convergence threshold (see module).
        v_max: per-objective upper bounds on any value (None or inf entries: no cap;
            then an unexplored extreme weight has infinite improvement).
        mode: "marginal" (AOLS: the corner with the largest improvement) or "corner"
            (the ablation: corner weights in turn, least recently explored first,
            without the bound; improvements are still computed for the log).
        region: extra half-spaces A w <= b restricting the proposed weights.
        tol: tie tolerance of the CCS pruning.
    """

    def __init__(
        self,
        n_objectives: int,
        *,
        epsilon: float = 1e-3,
        v_max: np.ndarray | None = None,
        mode: str = "marginal",
        region: Region | None = None,
        tol: float = PRUNE_TOL,
    ) -> None:
        if n_objectives < 2:
            raise ValueError("AOLS needs at least 2 objectives")
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if not (epsilon >= 0 and math.isfinite(epsilon)):
            raise ValueError(f"epsilon must be finite and >= 0, got {epsilon}")
        self.n_objectives = int(n_objectives)
        self.epsilon = float(epsilon)
        self.mode = mode
        self.tol = float(tol)
        self.v_max = None if v_max is None else self._vector(v_max, "v_max", allow_inf=True)
        self._region: Region | None = None
        self._members: list[Member] = []
        self._explored: list[Explored] = []
        self._next_id = 0
        self._cache: _Derived | None = None
        self.set_region(region)

    # ---- state -----------------------------------------------------------------------

    @property
    def region(self) -> Region | None:
        return self._region

    def set_region(self, region: Region | None) -> None:
        """Restrict proposals to ``region`` (None: the whole simplex). S is unchanged."""
        if region is not None and region.n_objectives != self.n_objectives:
            raise ValueError(
                f"region is for {region.n_objectives} objectives, AOLS for {self.n_objectives}"
            )
        self._region = region
        self._cache = None

    def set_v_max(self, v_max: np.ndarray | None) -> None:
        """Change the per-objective caps of the optimistic bound (the learner raises them
        as better values are measured). S and the explored weights are unchanged."""
        self.v_max = None if v_max is None else self._vector(v_max, "v_max", allow_inf=True)
        self._cache = None

    @property
    def members(self) -> list[Member]:
        return list(self._members)

    @property
    def values(self) -> np.ndarray:
        """S as an array of shape (|S|, I), members in insertion order."""
        return np.array([m.value for m in self._members]).reshape(-1, self.n_objectives)

    @property
    def labels(self) -> list[Any]:
        return [m.label for m in self._members]

    @property
    def ids(self) -> list[int]:
        return [m.id for m in self._members]

    @property
    def explored(self) -> list[Explored]:
        return list(self._explored)

    @property
    def explored_weights(self) -> np.ndarray:
        return np.array([e.weight for e in self._explored]).reshape(-1, self.n_objectives)

    def add_solution(self, w: np.ndarray, v: np.ndarray, label: Any = None) -> bool:
        """Record that training under ``w`` reached ``v``; True if v entered S.

        Members that v makes redundant leave S. A v equal (within tol) to a member does
        not enter: the older member is kept. ``label`` must be JSON-able to serialise.
        """
        w = self._vector(w, "w")
        if np.any(w < -WEIGHT_TOL) or abs(w.sum() - 1.0) > 1e-6:
            raise ValueError(f"w must lie on the simplex (>= 0, sum 1), got {w.tolist()}")
        v = self._vector(v, "v")
        pts = np.vstack([self.values, v[None, :]])
        keep = ccs_indices(pts, self.tol)
        new = len(self._members)
        entered = bool(new in keep)
        survivors = [self._members[i] for i in keep if i < new]
        if entered:
            survivors.append(Member(self._next_id, v, label))
            self._next_id += 1
        self._members = survivors
        self._explored.append(Explored(w, v, label, entered))
        self._cache = None
        return entered

    def add_member(self, v: np.ndarray, label: Any = None) -> bool:
        """Offer S a policy that was not trained under any weight (the untrained one);
        True if v entered S.

        Unlike :meth:`add_solution` it explores no weight: a policy nobody optimised is
        no evidence that nothing beats S anywhere, so the bound keeps no constraint for
        it. It still counts through V*_S, as every member of S does.
        """
        v = self._vector(v, "v")
        keep = ccs_indices(np.vstack([self.values, v[None, :]]), self.tol)
        new = len(self._members)
        entered = bool(new in keep)
        self._members = [self._members[i] for i in keep if i < new]
        if entered:
            self._members.append(Member(self._next_id, v, label))
            self._next_id += 1
        self._cache = None
        return entered

    # ---- derived -----------------------------------------------------------------------

    def _derived(self) -> _Derived:
        if self._cache is not None:
            return self._cache
        n = self.n_objectives
        ext = extreme_weights(n, self._region)
        left = np.array([not self._is_explored(e) for e in ext], dtype=bool)
        if not self._members:
            empty = Corners(np.zeros((0, n)), np.zeros(0))
            self._cache = _Derived(empty, np.zeros(0), np.zeros(0), ext[left])
            return self._cache
        S = self.values
        corners = corner_weights(S, self._region)
        W = self.explored_weights
        u = scalarised_max(S, W) if len(W) else np.zeros(0)
        bounds, deltas = improvements(
            corners.weights, corners.values, W, u, self.solver_slack(u), self.v_max
        )
        deltas = np.maximum(deltas, 0.0)  # V_US >= V*_S in exact arithmetic
        self._cache = _Derived(corners, bounds, deltas, ext[left])
        return self._cache

    def solver_slack(self, u: np.ndarray) -> np.ndarray:
        """The slack of each explored weight's constraint: epsilon, or more where the
        solver fell short. Training under w' that reached w'.v while S already reaches
        u' = V*_S(w') was at least u' - w'.v from optimal there, so it is no evidence
        that nothing beats S at w' by more than epsilon."""
        if not self._explored:
            return np.zeros(0)
        reached = np.array([float(e.weight @ e.value) for e in self._explored])
        return np.maximum(self.epsilon, u - reached)

    def _is_explored(self, w: np.ndarray) -> bool:
        W = self.explored_weights
        return bool(len(W)) and bool(np.any(np.max(np.abs(W - w), axis=1) <= WEIGHT_TOL))

    def _atol(self) -> float:
        S = self.values
        return 1e-9 * max(1.0, float(np.max(np.abs(S))) if S.size else 1.0)

    @property
    def corner_weights(self) -> np.ndarray:
        """Corner weights of V*_S inside the region, shape (m, I)."""
        return self._derived().corners.weights.copy()

    @property
    def bounds(self) -> np.ndarray:
        """V_US at each corner weight (+inf where unbounded)."""
        return self._derived().bounds.copy()

    @property
    def improvements(self) -> np.ndarray:
        """Delta = V_US - V*_S at each corner weight, clipped at 0 (+inf where unbounded)."""
        return self._derived().deltas.copy()

    @property
    def unexplored_extremes(self) -> np.ndarray:
        """Extreme weights of the region (the e_k inside it) not explored yet."""
        return self._derived().extremes_left.copy()

    def _marginal_index(self) -> int | None:
        d = self._derived()
        return int(np.argmax(d.deltas)) if len(d.deltas) else None

    @property
    def marginal_weight(self) -> np.ndarray | None:
        """The corner weight with the largest improvement (first in corner order on ties)."""
        k = self._marginal_index()
        return None if k is None else self._derived().corners.weights[k].copy()

    @property
    def delta_max(self) -> float:
        """The largest improvement over the corners; +inf while S is empty."""
        k = self._marginal_index()
        return float("inf") if k is None else float(self._derived().deltas[k])

    @property
    def delta_r(self) -> float:
        """Delta_max relative to |V_US| at the marginal weight (see relative_improvement);
        0 once Delta_max is within epsilon: that much is the bound's own slack at an
        explored weight, not an improvement, and where V_US is about 0 (normalised values
        cross zero) its ratio would read as a large gap in a converged bound."""
        k = self._marginal_index()
        if k is None:
            return 1.0
        d = self._derived()
        if d.deltas[k] <= self.epsilon + self._atol():
            return 0.0
        return relative_improvement(float(d.deltas[k]), float(d.bounds[k]))

    @property
    def converged(self) -> bool:
        """Marginal: extremes explored and Delta_max <= epsilon. Corner: every corner explored."""
        d = self._derived()
        if len(d.extremes_left) or not self._members:
            return False
        if self.mode == "corner":
            return all(self._is_explored(w) for w in d.corners.weights)
        return self.delta_max <= self.epsilon + self._atol()

    def next_weight(self) -> np.ndarray | None:
        """The weight to train under next.

        Unexplored extreme weights of the region come first (e_i for R_i). Then, in
        marginal mode, the marginal weight, or None once converged (the learner keeps
        its last weight); in corner mode, the corner weight explored least recently
        (never explored first, ties in corner order), so corner mode never returns None.
        """
        d = self._derived()
        if len(d.extremes_left):
            return d.extremes_left[0].copy()
        if not self._members:  # a region without simplex vertices and nothing solved yet
            return corner_weights(np.zeros((1, self.n_objectives)), self._region).weights[0]
        if self.mode == "marginal":
            return None if self.converged else self.marginal_weight
        W = self.explored_weights
        last = []
        for w in d.corners.weights:
            hits = np.flatnonzero(np.max(np.abs(W - w), axis=1) <= WEIGHT_TOL)
            last.append(int(hits[-1]) if len(hits) else -1)
        return d.corners.weights[int(np.argmin(last))].copy()

    # ---- logging and serialisation ---------------------------------------------------

    def summary(self) -> AolsSummary:
        """What the run log records: S, corners, improvements, marginal weight, Delta.

        JSON-safe: non-finite numbers (an infinite bound) become None.
        """
        d = self._derived()
        mw = self.marginal_weight
        return AolsSummary(
            members=[
                AolsMember(id=m.id, value=m.value.tolist(), label=m.label) for m in self._members
            ],
            corner_weights=d.corners.weights.tolist(),
            improvements=[_finite_or_none(x) for x in d.deltas],
            marginal_weight=None if mw is None else mw.tolist(),
            delta_max=_finite_or_none(self.delta_max),
            delta_r=_finite_or_none(self.delta_r),
            converged=self.converged,
        )

    def to_dict(self) -> dict:
        """The full state as JSON-able data; ``from_dict(to_dict())`` is an exact copy."""
        return {
            "format": FORMAT,
            "n_objectives": self.n_objectives,
            "epsilon": self.epsilon,
            "mode": self.mode,
            "tol": self.tol,
            "v_max": None if self.v_max is None else [_finite_or_none(x) for x in self.v_max],
            "region": None if self._region is None else self._region.to_dict(),
            "next_id": self._next_id,
            "members": [
                {"id": m.id, "value": m.value.tolist(), "label": m.label} for m in self._members
            ],
            "explored": [
                {
                    "weight": e.weight.tolist(),
                    "value": e.value.tolist(),
                    "label": e.label,
                    "entered": e.entered,
                }
                for e in self._explored
            ],
        }

    @classmethod
    def from_dict(cls, data: dict) -> AOLS:
        """Rebuild an AOLS from :meth:`to_dict` output (also after a JSON round trip)."""
        if data.get("format") != FORMAT:
            raise ValueError(
                f"not an AOLS state (format {data.get('format')!r}, expected {FORMAT!r})"
            )
        v_max = data["v_max"]
        if v_max is not None:
            v_max = [math.inf if x is None else x for x in v_max]
        region = None if data["region"] is None else Region.from_dict(data["region"])
        obj = cls(
            data["n_objectives"],
            epsilon=data["epsilon"],
            v_max=v_max,
            mode=data["mode"],
            region=region,
            tol=data["tol"],
        )
        obj._next_id = int(data["next_id"])
        obj._members = [
            Member(int(m["id"]), np.asarray(m["value"], dtype=float), m["label"])
            for m in data["members"]
        ]
        obj._explored = [
            Explored(
                np.asarray(e["weight"], dtype=float),
                np.asarray(e["value"], dtype=float),
                e["label"],
                bool(e["entered"]),
            )
            for e in data["explored"]
        ]
        return obj

    def _vector(self, x: np.ndarray, name: str, allow_inf: bool = False) -> np.ndarray:
        arr = np.asarray(x, dtype=float).reshape(-1)
        if arr.shape != (self.n_objectives,):
            raise ValueError(f"{name} must have {self.n_objectives} entries, got {arr.shape[0]}")
        ok = ~np.isnan(arr) & (np.isfinite(arr) | (allow_inf and np.isposinf(arr)))
        if not np.all(ok):
            raise ValueError(f"{name} must be finite, got {arr.tolist()}")
        return arr.copy()
