"""torch's Adam, stepped as one vector: the same numbers, a handful of kernels a step.

The PPO update takes 320 optimiser steps per rollout over 13 small tensors (a
64-64 actor and critic). torch's ``foreach`` Adam has no fused CPU kernels: each
``_foreach_*`` call loops over the tensors in C++, so one step is about 100
kernel launches plus 26 ``.item()`` calls for the bias corrections. The
moments here live in two flat buffers (each parameter's state holds views of
them) and the gradients are concatenated once, so a step is 10 kernels on
12k floats.

Why not ``fused=True``: its kernel rounds differently (the parameters after
one PPO update differ from foreach Adam's), so every seeded result v2f has
recorded would move. This class runs the same elementwise operations in the
same order as ``torch.optim.adam._multi_tensor_adam`` (no weight decay, no
amsgrad, a float learning rate), so it is a pure speed-up;
``tests/test_flat_adam.py`` holds it to torch's Adam bit for bit, through
``state_dict`` round trips in both directions. Anything else (a missing
gradient, other options, steps that disagree after loading an odd state)
falls back to torch's own step.
"""

from __future__ import annotations

from collections.abc import Iterable

import torch


class FlatAdam(torch.optim.Adam):
    """Adam (``foreach=True``) over one parameter group, stepped on flat buffers."""

    def __init__(self, params: Iterable[torch.nn.Parameter], lr: float, eps: float):
        super().__init__(params, lr=lr, eps=eps, foreach=True)
        if len(self.param_groups) != 1:
            raise ValueError("FlatAdam takes one parameter group")
        self._params: list[torch.Tensor] = list(self.param_groups[0]["params"])
        self._sizes = [p.numel() for p in self._params]
        self._moments: tuple[torch.Tensor, torch.Tensor] | None = None
        self._views: list[torch.Tensor] = []  # each parameter's exp_avg, a view of the buffer

    def _flat_moments(self) -> tuple[torch.Tensor, torch.Tensor] | None:
        """The flat (exp_avg, exp_avg_sq) that every parameter's state views; built on
        the first step, and again after ``load_state_dict`` put other tensors there.
        None where the flat step would not be torch's (then torch's step runs)."""
        states = [self.state.get(p, {}) for p in self._params]
        if self._moments is not None and all(
            s.get("exp_avg") is view for s, view in zip(states, self._views, strict=True)
        ):
            return self._moments
        if any(states) and not all(states):
            return None  # some parameters never stepped: their steps differ
        if all(states):
            steps = {float(s["step"]) for s in states}
            if len(steps) != 1:
                return None
        first = self._params[0]
        exp_avg = torch.zeros(sum(self._sizes), dtype=first.dtype, device=first.device)
        exp_avg_sq = torch.zeros_like(exp_avg)
        for p, m, v in zip(
            self._params, exp_avg.split(self._sizes), exp_avg_sq.split(self._sizes), strict=True
        ):
            state = self.state[p]
            if state:  # loaded moments move into the buffers, unchanged
                m.copy_(state["exp_avg"].reshape(-1))
                v.copy_(state["exp_avg_sq"].reshape(-1))
            else:  # as torch's Adam initialises a state
                state["step"] = torch.tensor(0.0, dtype=_scalar_dtype())
            state["exp_avg"], state["exp_avg_sq"] = m.view_as(p), v.view_as(p)
        self._moments = exp_avg, exp_avg_sq
        self._views = [self.state[p]["exp_avg"] for p in self._params]
        return self._moments

    def _plain(self) -> bool:
        group = self.param_groups[0]
        options = ("amsgrad", "maximize", "capturable", "differentiable", "fused")
        return (
            group["weight_decay"] == 0
            and not any(group.get(k) for k in options)
            and isinstance(group["lr"], float)
            and all(p.grad is not None and not p.grad.is_sparse for p in self._params)
        )

    @torch.no_grad()
    def step(self, closure=None):
        moments = self._flat_moments() if closure is None and self._plain() else None
        if moments is None:
            self._moments = None  # torch's step may leave the step counts unequal
            return super().step(closure)
        exp_avg, exp_avg_sq = moments
        group = self.param_groups[0]
        beta1, beta2 = group["betas"]
        lr, eps = group["lr"], group["eps"]
        steps = [self.state[p]["step"] for p in self._params]
        torch._foreach_add_(steps, torch.tensor(1.0), alpha=1.0)
        step = steps[0].item()

        grad = torch.cat([p.grad.reshape(-1) for p in self._params])
        exp_avg.lerp_(grad, 1 - beta1)
        exp_avg_sq.mul_(beta2)
        exp_avg_sq.addcmul_(grad, grad, value=1 - beta2)
        step_size = (lr / (1 - beta1**step)) * -1
        denom = exp_avg_sq.sqrt()
        denom.div_((1 - beta2**step) ** 0.5)
        denom.add_(eps)
        flat = torch.cat([p.reshape(-1) for p in self._params])
        flat.addcdiv_(exp_avg, denom, value=step_size)
        views = [x.view_as(p) for x, p in zip(flat.split(self._sizes), self._params, strict=True)]
        torch._foreach_copy_(self._params, views)
        return None


def _scalar_dtype() -> torch.dtype:
    """The dtype torch's Adam gives a state's step counter."""
    return torch.float64 if torch.get_default_dtype() == torch.float64 else torch.float32
