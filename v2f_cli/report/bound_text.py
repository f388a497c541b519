"""AOLS's final bound as a user reads it, in `v2f train`'s summary and `v2f ccs RUN`.

Delta_max is the largest improvement V_US(w) - V*_S(w) over the corner weights, on
normalised objectives (raw value / the run's objective scale): by AOLS's optimistic
bound, at no weight w can a policy's w.v beat the best member of S by more than it, if
each explored weight's segment came within epsilon of the best there.
Delta_r divides it by |V_US| at the marginal weight; normalised values cross zero, so
a Delta_r of 4.68 was a gap of 3.67 units (Ant, `make run`) and, alone, reads as a
468% one. So the absolute gap comes first, in words, and Delta_r only beside it.
``None`` is infinite: the bound is unbounded until every extreme weight is explored.
"""

from __future__ import annotations

from v2f_cli.number_text import fixed, general

#: Decimals of Delta_max (as the corner table's improvements) and of Delta_r.
DELTA_MAX_DECIMALS = 5
DELTA_R_DECIMALS = 4

UNITS = "normalised units (objective / its scale)"
RELATIVE = "relative: Delta_max / |V_US| at the marginal weight"


def delta_max_text(delta_max: float | None) -> str:
    """``3.67000 normalised units (objective / its scale)``, or ``infinite``."""
    if delta_max is None:
        return "infinite"
    return f"{fixed(delta_max, DELTA_MAX_DECIMALS)} {UNITS}"


def delta_r_text(delta_r: float | None) -> str:
    """``4.6800 (relative: ...)``: marked as relative wherever it is printed."""
    value = "infinite" if delta_r is None else fixed(delta_r, DELTA_R_DECIMALS)
    return f"{value} ({RELATIVE})"


def bound_meaning(delta_max: float | None, whole_simplex: bool, converged: bool) -> str:
    """What the bound promises, in one sentence, over the weights it covers."""
    where = (
        "at any weight on the normalised objectives"
        if whole_simplex
        else "at any weight inside the last phase's region"
    )
    if delta_max is None:
        return (
            f"no bound yet {where}: an extreme weight was never explored, so AOLS's "
            "optimistic bound is unbounded"
        )
    # The bound trusts each explored weight's segment to be within epsilon of the best
    # there; specialists trained at one weight beat it on toy, Ant and mo-halfcheetah
    # (docs/REPRODUCTION.md), so the sentence says what it assumes and how to check it.
    meaning = (
        f"AOLS's optimistic bound: no policy beats the best member of S by more than "
        f"{fixed(delta_max, DELTA_MAX_DECIMALS)} normalised units {where}, if each "
        "explored weight's segment came within epsilon of the best there (short "
        "segments need not: 'v2f ccs RUN --against OTHER' checks it against measured "
        "policies)"
    )
    return meaning + ("; AOLS converged (Delta_max within its epsilon)" if converged else "")


def delta_r_note(delta_max: float | None, delta_r: float | None) -> list[str]:
    """Why a Delta_r above 1 is not a 100%+ gap: it divides by |V_US| at the marginal
    weight, and normalised values cross zero, so a small |V_US| inflates it."""
    if delta_max is None or delta_r is None or delta_r <= 1.0 or delta_max <= 0:
        return []
    bound = delta_max / delta_r
    return [
        f"Delta_r exceeds 1 because |V_US| at the marginal weight is {general(bound)}, less "
        "than the gap itself (normalised values cross zero): Delta_max is the gap to read"
    ]
