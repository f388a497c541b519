"""Alternatives to the chosen policy: the paper's Algorithm 2 (AV2f) over a finite set.

An explanation says why the chosen policy beats the policies that a person might
have preferred: one that is better on some objective, bought with the others.
AV2f finds them. For each objective i it asks for a candidate at least one step
``delta_v[i]`` better than the chosen policy on i and, among those, takes the
one that gives up the least on the other objectives (their utility under the
preference). Then it raises the bar a step and asks again, up to ``max_v[i]``,
until it holds ``max_count[i]`` alternatives for i.

The paper poses each question as a new planning problem. Here the candidates are
the evaluated CCS members (each a replayable snapshot), so every question is an
exact search over a finite set: every alternative named is a real policy, and
every number is one that was measured.

Readings of the paper's pseudocode (its Algorithm 2), and why:

- **Step count.** The inner loop runs ``while V_i <= M_Vi - dV_i and count_i <=
  M_i``. With ``<=`` on the count it would return ``M_i + 1`` alternatives, while
  the text says "up to M_i". We use ``count_i < M_i``.
- **First target.** ``V_i`` starts at the chosen value and is raised *before* the
  search, so the first target is ``chosen_i + dV_i``: an alternative is at least
  one step better on i. The cap ``V_i <= M_Vi - dV_i`` before raising means every
  target is ``<= M_Vi``. A candidate may exceed ``M_Vi``; only targets are capped.
- **Duplicates.** ``Pi' <- Pi' U {V'}`` is a set union, yet the count rises on
  every hit, so a candidate found again at a higher target would use up a slot
  without adding an alternative. We count only new alternatives, so ``M_i``
  bounds what is returned, as the text says. A duplicate also adds nothing to
  the drop rule: the same candidate already dropped what it could.
- **"argmax over V-bar_{not i}".** The best utility over the *other* objectives,
  ``sum_{j != i} p_j v_j``: objective i only has to meet its target, as in the
  paper's "new planning problem with I-1 objectives". Ties go to the larger
  ``v_i`` (more of what was asked for at the same price), then to the smaller id,
  so the answer never depends on the candidates' order.
- **Drop rule.** After an alternative for i is recorded, every other objective j
  that it improves by at least ``dV_j`` leaves D: that direction already has an
  alternative to show. D is explored in reward-vector order, so this only skips
  objectives after i. (The pseudocode writes the test as ``V'_j >= V^pi_j +
  dV_j``, we read it the same way.) One consequence: the same policy cannot be
  an alternative for two objectives, since meeting j's target means improving j
  by at least ``dV_j``, which would have dropped j (or i) already.
- **The chosen policy** is excluded by id, not by value: a different policy with
  identical values is a genuine alternative (it just never meets a target).

Floating point: targets are ``chosen_i + k * dV_i`` (no accumulated drift), and
every comparison allows a relative tolerance of ``1e-9`` so that a candidate
lying exactly on a target or on ``M_Vi`` (as the defaults produce) is not lost to
rounding.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

#: Default step as a fraction of each objective's range over the candidates.
DEFAULT_STEP_FRACTION = 0.1
#: Default number of alternatives per objective (the paper's figure shows one each).
DEFAULT_MAX_COUNT = 1
#: Smallest default step, relative to the objective's magnitude (at least 1): keeps
#: the step positive when every candidate has the same value.
STEP_FLOOR = 1e-6
#: Relative tolerance of every comparison against a target or a cap.
REL_TOL = 1e-9


class ExplainInputError(ValueError):
    """Inputs the engine cannot explain (bad shapes, non-finite numbers, a step <= 0).

    A ``ValueError`` so the engine stays free of the CLI; the command layer turns
    it into a one-line user error.
    """


class Alternative(BaseModel):
    """One alternative policy found by AV2f, with everything a sentence needs."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    objective: int = Field(description="Index of the objective it was searched for.")
    objective_name: str = Field(description="That objective's name.")
    target: float = Field(description="The target on that objective it was found for.")
    id: str = Field(description="The candidate's id (a replayable snapshot).")
    values: list[float] = Field(description="Its raw objective values, reward-vector order.")
    deltas: list[float] = Field(description="values - chosen values (positive is better).")
    utility: float = Field(description="p . values under the preference.")
    chosen_utility: float = Field(description="p . chosen values under the same preference.")


def tolerance(x: float) -> float:
    """The slack allowed when comparing against ``x``: tiny, relative, at least absolute."""
    return REL_TOL * max(1.0, abs(float(x)))


def _as_vector(name: str, x, size: int | None = None) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1:
        raise ExplainInputError(f"{name} must be a vector, got shape {arr.shape}")
    if size is not None and arr.shape[0] != size:
        raise ExplainInputError(f"{name} has {arr.shape[0]} entries, expected {size}")
    if not np.all(np.isfinite(arr)):
        raise ExplainInputError(f"{name} has non-finite entries: {arr.tolist()}")
    return arr


def _as_matrix(name: str, x, cols: int) -> np.ndarray:
    arr = np.asarray(x, dtype=float)
    if arr.size == 0:
        return arr.reshape(0, cols)
    if arr.ndim != 2 or arr.shape[1] != cols:
        raise ExplainInputError(f"{name} must have shape (K, {cols}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ExplainInputError(f"{name} has non-finite entries")
    return arr


def default_parameters(chosen, candidates) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The defaults for ``(delta_v, max_v, max_count)``, derived from the values at hand.

    Over the candidates and the chosen policy together, per objective:

    - ``delta_v = max(range / 10, 1e-6 * max(1, |largest magnitude|))``: ten steps
      span the range, so an alternative must be a visible improvement, and the
      floor keeps the step positive when the range is zero;
    - ``max_v = the largest value``: no target beyond what some policy reaches;
    - ``max_count = 1``: one alternative per objective, as in the paper's figure.

    The CLI shows these so a user can see, and override, what was used.
    """
    chosen = _as_vector("chosen", chosen)
    cands = _as_matrix("candidates", candidates, chosen.shape[0])
    every = np.vstack([cands, chosen[None, :]])
    hi = every.max(axis=0)
    lo = every.min(axis=0)
    magnitude = np.maximum(1.0, np.maximum(np.abs(hi), np.abs(lo)))
    delta_v = np.maximum((hi - lo) * DEFAULT_STEP_FRACTION, STEP_FLOOR * magnitude)
    max_count = np.full(chosen.shape[0], DEFAULT_MAX_COUNT, dtype=int)
    return delta_v, hi.copy(), max_count


def meets_target(value: np.ndarray | float, target: float) -> np.ndarray | bool:
    return value >= target - tolerance(target)


def find_alternatives(
    chosen,
    candidates,
    preference,
    delta_v,
    max_v,
    max_count,
    ids: list[str],
    *,
    chosen_id: str | None,
    names: list[str] | None = None,
) -> list[Alternative]:
    """Run AV2f over a finite candidate set; see the module docstring for the readings.

    ``chosen`` (I,) are the chosen policy's values, ``candidates`` (K, I) the
    evaluated policies with ``ids`` (K,); the one whose id is ``chosen_id`` is
    never its own alternative (``None``: the chosen policy is not among them).
    ``names`` label the objectives (default ``"0"``, ``"1"``, ...). Returns the
    alternatives in the order found: by objective, then by rising target.
    """
    chosen = _as_vector("chosen", chosen)
    n_obj = chosen.shape[0]
    cands = _as_matrix("candidates", candidates, n_obj)
    pref = _as_vector("preference", preference, n_obj)
    step = _as_vector("delta_v", delta_v, n_obj)
    cap = _as_vector("max_v", max_v, n_obj)
    counts = np.asarray(max_count)
    if counts.shape != (n_obj,) or not np.all(counts == np.round(counts)):
        raise ExplainInputError(f"max_count must be {n_obj} whole numbers, got {counts.tolist()}")
    counts = counts.astype(int)
    if np.any(counts < 0):
        raise ExplainInputError(f"max_count must be >= 0, got {counts.tolist()}")
    if np.any(step <= 0):
        raise ExplainInputError(f"delta_v must be > 0 for every objective, got {step.tolist()}")
    if len(ids) != cands.shape[0]:
        raise ExplainInputError(f"{len(ids)} ids for {cands.shape[0]} candidates")
    if len(set(ids)) != len(ids):
        raise ExplainInputError("candidate ids must be unique")
    if names is None:
        names = [str(i) for i in range(n_obj)]
    if len(names) != n_obj:
        raise ExplainInputError(f"{len(names)} objective names for {n_obj} objectives")

    others = [k for k, cid in enumerate(ids) if cid != chosen_id]
    chosen_utility = float(chosen @ pref)
    found: list[Alternative] = []
    to_explore = list(range(n_obj))  # D, explored in reward-vector order

    while to_explore:
        i = to_explore.pop(0)
        if counts[i] == 0 or not others:
            continue
        pool = cands[others]
        rest = [j for j in range(n_obj) if j != i]
        other_utility = pool[:, rest] @ pref[rest]
        # Best first: other objectives' utility, then more of objective i, then id.
        ranked = sorted(
            range(len(others)), key=lambda r: (-other_utility[r], -pool[r, i], ids[others[r]])
        )
        recorded: set[str] = set()
        k = 0
        while len(recorded) < counts[i]:
            k += 1
            target = chosen[i] + k * step[i]
            if target > cap[i] + tolerance(cap[i]):
                break
            feasible = np.asarray(meets_target(pool[:, i], target))
            if not np.any(feasible):
                break  # the feasible set only shrinks as the target rises
            best = next(r for r in ranked if feasible[r])
            cid = ids[others[best]]
            if cid not in recorded:
                recorded.add(cid)
                values = pool[best]
                found.append(
                    Alternative(
                        objective=i,
                        objective_name=names[i],
                        target=float(target),
                        id=cid,
                        values=values.tolist(),
                        deltas=(values - chosen).tolist(),
                        utility=float(values @ pref),
                        chosen_utility=chosen_utility,
                    )
                )
                for j in rest:
                    if j in to_explore and meets_target(values[j], chosen[j] + step[j]):
                        to_explore.remove(j)
            # Until the target passes the lowest feasible value the feasible set,
            # and so the answer, stays the same: jump to the first step past it.
            lowest = pool[feasible, i].min()
            nxt = max(k + 1, int(np.floor((lowest - chosen[i]) / step[i])))
            while meets_target(lowest, chosen[i] + nxt * step[i]):
                nxt += 1
            k = nxt - 1
    return found
