"""Running statistics: observation normalisation, and the objective scales' estimate.

All statistics are numpy float64 (float32 loses digits of a mean after a few
million samples). ``state_dict()`` holds only plain lists, floats and bools,
so it survives JSON and ``torch.load(..., weights_only=True)``; what the
policy needs at eval time travels with the checkpoint (STYLE.md).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np


def _shape(shape: int | Sequence[int]) -> tuple[int, ...]:
    return (int(shape),) if isinstance(shape, int | np.integer) else tuple(int(s) for s in shape)


class RunningMeanStd:
    """Mean and (population) variance of a stream of batches.

    ``update`` merges a batch's moments with Chan et al.'s parallel form of
    Welford's algorithm, which stays accurate for large counts and needs no
    per-sample loop. Before the first update the mean is 0 and the variance 1,
    so normalising with fresh statistics is the identity.
    """

    def __init__(self, shape: int | Sequence[int] = ()):
        self.shape = _shape(shape)
        self.mean = np.zeros(self.shape, np.float64)
        self.var = np.ones(self.shape, np.float64)
        self.count = 0.0

    def update(self, batch: Any) -> None:
        """Merge a batch of shape (B, *shape)."""
        x = np.asarray(batch, dtype=np.float64)
        if x.shape[1:] != self.shape:
            raise ValueError(f"batch must be (B, *{self.shape}), got shape {x.shape}")
        n = x.shape[0]
        if n == 0:
            return
        self.update_from_moments(x.mean(axis=0), x.var(axis=0), n)

    def update_from_moments(self, batch_mean: Any, batch_var: Any, batch_count: float) -> None:
        """Merge a batch given by its mean, population variance and size."""
        total = self.count + batch_count
        delta = batch_mean - self.mean
        m2 = (
            self.var * self.count
            + batch_var * batch_count
            + delta**2 * (self.count * batch_count / total)
        )
        self.mean = self.mean + delta * (batch_count / total)
        self.var = m2 / total
        self.count = float(total)

    def state_dict(self) -> dict[str, Any]:
        return {
            "shape": list(self.shape),
            "mean": np.asarray(self.mean).tolist(),
            "var": np.asarray(self.var).tolist(),
            "count": float(self.count),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        shape = _shape(state["shape"])
        if shape != self.shape:
            raise ValueError(f"statistics are for shape {shape}, this one has shape {self.shape}")
        self.mean = np.asarray(state["mean"], np.float64).reshape(shape)
        self.var = np.asarray(state["var"], np.float64).reshape(shape)
        self.count = float(state["count"])


class ObsNormalizer:
    """``clip((obs - mean) / sqrt(var + eps), -clip, clip)`` with running statistics.

    ``freeze()`` stops updates (evaluation, or after a warm-up), so the
    policy sees a fixed input transform.
    """

    def __init__(self, shape: int | Sequence[int], clip: float = 10.0, eps: float = 1e-8):
        self.rms = RunningMeanStd(shape)
        self.clip = float(clip)
        self.eps = float(eps)
        self.frozen = False

    def freeze(self) -> None:
        self.frozen = True

    def normalize(self, obs: Any, update: bool) -> np.ndarray:
        """Normalise a batch (B, *shape) or one observation (*shape); float32 out.

        With ``update`` (and not frozen) the batch first enters the statistics,
        so the first batch is already normalised by itself.
        """
        x = np.asarray(obs, dtype=np.float64)
        if update:
            self.observe(x[None] if x.shape == self.rms.shape else x)
        return _standardize(x, self.rms.mean, np.sqrt(self.rms.var + self.eps), self.clip)

    def transform(self) -> Callable[[Any], np.ndarray]:
        """``normalize(obs, update=False)`` with the statistics as they are now, their
        square root taken once: a rollout whose statistics stay fixed calls it once per
        arrival on a few rows. The same operations, so the same numbers."""
        mean, std, clip = self.rms.mean, np.sqrt(self.rms.var + self.eps), self.clip
        return lambda obs: _standardize(np.asarray(obs, dtype=np.float64), mean, std, clip)

    def observe(self, batch: Any) -> None:
        """Fold a batch (B, *shape) into the statistics, unless frozen."""
        if not self.frozen:
            self.rms.update(batch)

    def state_dict(self) -> dict[str, Any]:
        return {
            "rms": self.rms.state_dict(),
            "clip": self.clip,
            "eps": self.eps,
            "frozen": self.frozen,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.rms.load_state_dict(state["rms"])
        self.clip = float(state["clip"])
        self.eps = float(state["eps"])
        self.frozen = bool(state["frozen"])


def _standardize(x: np.ndarray, mean: Any, std: Any, clip: float) -> np.ndarray:
    # np.clip's result, without its Python wrapper (a rollout calls this per arrival)
    return np.minimum(np.maximum((x - mean) / std, -clip), clip).astype(np.float32)


def discounted_return_std(
    rewards: np.ndarray, done: np.ndarray, gamma: float, eps: float = 1e-8
) -> np.ndarray:
    """Per-objective std of the running discounted return over a (T, N, I) rollout.

    Each copy keeps ``G <- gamma * G + r``, reset to 0 after a step with
    ``done`` (the next reward belongs to a new episode, whether the last one
    terminated or was truncated); every step's G of every copy enters one
    :class:`RunningMeanStd` per objective. Returns ``sqrt(var + eps)``, (I,).
    Objective j's rewards never change objective i's figure. The learner
    divides reward component i by it, once, so that objectives on wildly
    different scales (Ant's survive ~1 per step, contact ~1e-3) mean something
    to a weight; logged returns, the CCS and explanations stay raw.
    """
    r = np.asarray(rewards, dtype=np.float64)
    d = np.asarray(done, dtype=bool)
    if r.ndim != 3 or d.shape != r.shape[:2]:
        raise ValueError(f"rewards must be (T, N, I) and done (T, N), got {r.shape}, {d.shape}")
    if not 0.0 <= gamma <= 1.0:
        raise ValueError(f"gamma must lie in [0, 1], got {gamma}")
    rms = RunningMeanStd((r.shape[2],))
    returns = np.zeros(r.shape[1:])
    for t in range(r.shape[0]):
        returns = gamma * returns + r[t]
        rms.update(returns)
        returns[d[t]] = 0.0
    return np.sqrt(rms.var + eps)


class PixelScaling:
    """Pixel observations' normalisation: values 0..255 scaled to [0, 1], nothing learned.

    It has :class:`ObsNormalizer`'s interface and travels the same way (in checkpoints
    and snapshots, ``state_dict`` with ``kind = "scale"``), so a snapshot says how its
    policy's inputs were prepared whichever kind it holds.
    """

    kind = "scale"

    def __init__(self, scale: float = 1.0 / 255.0):
        self.scale = float(scale)
        self.frozen = True  # there are no statistics to update

    def freeze(self) -> None:
        pass

    def normalize(self, obs: Any, update: bool) -> np.ndarray:
        return (np.asarray(obs, dtype=np.float32) * np.float32(self.scale)).astype(np.float32)

    def state_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "scale": self.scale}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state.get("kind") != self.kind:
            raise ValueError(f"not pixel scaling: {state}")
        self.scale = float(state["scale"])


def normalizer_from_state(state: dict[str, Any], obs_dim: int) -> ObsNormalizer | PixelScaling:
    """The normaliser a checkpoint's or snapshot's ``obs_norm`` entry describes."""
    norm: ObsNormalizer | PixelScaling
    norm = PixelScaling() if state.get("kind") == PixelScaling.kind else ObsNormalizer(obs_dim)
    norm.load_state_dict(state)
    return norm
