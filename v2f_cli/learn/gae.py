"""Per-objective generalised advantage estimation (GAE).

V2f-MORL keeps one critic per objective, so GAE runs once per rollout on
I-column rewards and values. GAE is linear in rewards and values, hence the
advantage under a weight w is ``scalarize(A, w) = A @ w``: one per-objective
pass serves every weight at the cost of a dot product (DESIGN.md,
"Scalarization"). ``tests/test_gae.py`` checks that identity.

Notation for one step t of env n:

    delta_t = r_t + gamma * (1 - terminated_t) * V(s_{t+1}) - V(s_t)
    A_t     = delta_t + gamma * lam * (1 - done_t) * A_{t+1}

``terminated`` removes the bootstrap (the episode really ended: the future is
worth 0). ``done = terminated | truncated`` only cuts the trace, because the
next row of the rollout belongs to a new episode. A truncated step keeps its
bootstrap: ``next_values`` holds the critic's value of the true final
observation, so a time limit is never mistaken for a terminal state.
"""

from __future__ import annotations

import torch


def per_objective_gae(
    rewards: torch.Tensor,
    values: torch.Tensor,
    next_values: torch.Tensor,
    terminated: torch.Tensor,
    done: torch.Tensor,
    gamma: float,
    lam: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """GAE advantages and lambda-returns for every env and objective at once.

    Args:
        rewards: (T, N, I) reward vectors.
        values: (T, N, I), V_i(s_t) from the critics.
        next_values: (T, N, I), V_i(s_{t+1}); for a truncated step the value of
            the true final observation, for the last row the value of the
            observation the rollout stopped at. Ignored where ``terminated``.
        terminated: (T, N) bool, a true terminal state (no bootstrap).
        done: (T, N) bool, ``terminated | truncated`` (the trace is cut here).
        gamma: discount in [0, 1].
        lam: GAE lambda in [0, 1].

    Returns:
        ``(advantages, returns)``, both (T, N, I), with ``returns = advantages
        + values`` (the targets of the critics).
    """
    if rewards.ndim != 3:
        raise ValueError(f"rewards must be (T, N, I), got shape {tuple(rewards.shape)}")
    for name, x in (("values", values), ("next_values", next_values)):
        if x.shape != rewards.shape:
            raise ValueError(
                f"{name} must have the shape of rewards {tuple(rewards.shape)}, "
                f"got {tuple(x.shape)}"
            )
    for name, x in (("terminated", terminated), ("done", done)):
        if x.shape != rewards.shape[:2]:
            raise ValueError(
                f"{name} must be (T, N) = {tuple(rewards.shape[:2])}, got {tuple(x.shape)}"
            )
    if not 0.0 <= gamma <= 1.0 or not 0.0 <= lam <= 1.0:
        raise ValueError(f"gamma and lam must lie in [0, 1], got gamma={gamma}, lam={lam}")

    dtype = rewards.dtype
    # Trailing objective axis so the (T, N) masks broadcast over I.
    bootstrap = (~terminated.bool()).to(dtype).unsqueeze(-1)
    carry = (~done.bool()).to(dtype).unsqueeze(-1)

    # All deltas at once; only the recursion over time needs a loop.
    deltas = rewards + gamma * bootstrap * next_values - values
    decay = (gamma * lam) * carry

    advantages = torch.empty_like(deltas)
    running = torch.zeros_like(deltas[0])
    for t in range(rewards.shape[0] - 1, -1, -1):
        running = deltas[t] + decay[t] * running
        advantages[t] = running
    return advantages, advantages + values


def scalarize(advantages: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """Advantages under weight w: ``advantages @ weight``.

    Works for any leading shape: (T, N, I) -> (T, N), (B, I) -> (B,).
    """
    if weight.ndim != 1 or weight.shape[0] != advantages.shape[-1]:
        raise ValueError(
            f"weight must be ({advantages.shape[-1]},) to match the advantages' objective axis, "
            f"got shape {tuple(weight.shape)}"
        )
    return advantages @ weight.to(advantages.dtype)
