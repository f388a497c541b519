"""Collect one on-policy rollout of T steps from N copies into preallocated tensors.

Rewards are stored already divided by the frozen objective scales, so the
critics learn normalised objectives and a weight w means the same thing to
PPO and to AOLS. Where a copy was truncated, the critics' value of its true
final observation is stored for bootstrapping; the reset observation that
follows never leaks into the targets.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch

from v2f_cli.envs.interface import Episode, StepPipeline, VectorEnv
from v2f_cli.learn.model_spec import Network
from v2f_cli.learn.normalize import ObsNormalizer, PixelScaling


@dataclass
class Rollout:
    obs: torch.Tensor  # (T, N, D) normalised, as the policy saw them
    actions: torch.Tensor  # (T, N, A) the sampled (unclipped) actions
    logprobs: torch.Tensor  # (T, N)
    values: torch.Tensor  # (T, N, I)
    next_values: torch.Tensor  # (T, N, I)
    rewards: torch.Tensor  # (T, N, I) normalised rewards
    terminated: torch.Tensor  # (T, N) bool
    done: torch.Tensor  # (T, N) bool
    episodes: list[Episode] = field(default_factory=list)


class RolloutCollector:
    """Owns the rollout buffers and the current observation between iterations."""

    def __init__(
        self,
        env: VectorEnv,
        obs_norm: ObsNormalizer | PixelScaling | None,
        num_steps: int,
        device: torch.device | None = None,
    ):
        self.env = env
        # Where the network runs; the buffers stay on the CPU (GAE and logs read them).
        self.device = torch.device("cpu") if device is None else device
        self.obs_norm = obs_norm
        self.num_steps = num_steps
        n, i = env.num_envs, env.n_objectives
        obs_dim = env.obs_dim
        act_shape = env.single_action_space.shape
        t = num_steps
        self.buf = Rollout(
            obs=torch.zeros((t, n, obs_dim)),
            actions=torch.zeros((t, n, *act_shape)),
            logprobs=torch.zeros((t, n)),
            values=torch.zeros((t, n, i)),
            next_values=torch.zeros((t, n, i)),
            rewards=torch.zeros((t, n, i)),
            terminated=torch.zeros((t, n), dtype=torch.bool),
            done=torch.zeros((t, n), dtype=torch.bool),
        )
        self.low = env.single_action_space.low
        self.high = env.single_action_space.high
        self.obs: np.ndarray | None = None
        # The observation left over from the last rollout is already in the running
        # statistics; counting it again at the next start would weight it twice.
        self.obs_counted = False

    def start(self, seed: int) -> None:
        self.obs = self.env.reset(seed=seed)
        self.obs_counted = False

    def resume(self) -> None:
        """Continue from the env's restored state (after ``env.set_state``)."""
        self.obs = self.env.observations
        self.obs_counted = True

    def _normalize(self, obs: np.ndarray, update: bool) -> np.ndarray:
        if self.obs_norm is None:
            return obs.astype(np.float32, copy=False)
        return self.obs_norm.normalize(obs, update=update)

    def _frozen_normalize(self) -> Callable[[np.ndarray], np.ndarray]:
        """``_normalize(obs, update=False)`` for a rollout whose statistics stay fixed."""
        if isinstance(self.obs_norm, ObsNormalizer):
            return self.obs_norm.transform()
        return lambda obs: self._normalize(obs, update=False)

    @torch.no_grad()
    def collect(self, model: Network, scales: np.ndarray | None) -> Rollout:
        """Run the current policy for T steps. ``scales=None`` stores raw rewards.
        An engine with a pipeline steps each copy as soon as its last step is back."""
        pipe = self.env.pipeline()
        if pipe is not None:
            return self._collect_pipelined(pipe, model, scales)
        return self._collect_lockstep(model, scales)

    def _collect_lockstep(self, model: Network, scales: np.ndarray | None) -> Rollout:
        """Every copy steps together, T times.

        Per step only the actor's mean runs (to sample the action). The policy
        does not change during a rollout, so the log-probabilities and the
        critics' values are the same numbers when computed afterwards, in one
        batched pass over all T x N observations instead of T small ones.
        """
        b = self.buf
        t_steps, n = b.logprobs.shape
        episodes: list[Episode] = []
        cut_at: list[tuple[int, int]] = []
        cut_obs: list[np.ndarray] = []
        inv_scale = None if scales is None else 1.0 / np.asarray(scales)
        if self.obs is None:
            raise RuntimeError("start() or resume() the collector before collecting")
        obs = self._normalize(self.obs, update=not self.obs_counted)
        self.obs_counted = True
        on = self.device
        mean_of = model.mean_function()
        std = model.actor_log_std.detach().exp()
        for t in range(t_steps):
            obs_t = torch.from_numpy(obs)
            mean = mean_of(obs_t.to(on))
            # GaussianActor.act's draw, on the cheaper mean.
            action = torch.normal(mean, std.expand_as(mean)).cpu()
            b.obs[t] = obs_t
            b.actions[t] = action
            # The env sees actions clipped to its box; PPO keeps the sampled ones.
            res = self.env.step(np.clip(action.numpy(), self.low, self.high))
            rewards = res.rewards if inv_scale is None else res.rewards * inv_scale
            b.rewards[t] = torch.from_numpy(rewards)
            b.terminated[t] = torch.from_numpy(res.terminated)
            b.done[t] = torch.from_numpy(res.terminated | res.truncated)
            cut = np.flatnonzero(res.truncated & ~res.terminated)
            if len(cut):
                cut_at += [(t, int(copy)) for copy in cut]
                cut_obs.append(self._normalize(res.final_obs[cut], update=False))
            episodes.extend(res.episodes)
            obs = self._normalize(res.obs, update=True)
        self.obs = res.obs
        final = np.concatenate(cut_obs) if cut_obs else None
        self._evaluate_rollout(model, obs, cut_at, final)
        b.episodes = episodes
        return b

    def _evaluate_rollout(
        self,
        model: Network,
        last_obs: np.ndarray,
        cut_at: list[tuple[int, int]],
        cut_obs: np.ndarray | None,
    ) -> None:
        """Log-probabilities, values and next values of the stored rollout, in one pass.

        ``last_obs``: the normalised observations after step T; ``cut_at``: the
        (step, copy) of each time-limit truncation, in (step, copy) order, with
        ``cut_obs`` their normalised true final observations, one row each: a
        truncated copy bootstraps from its final observation, not from the reset
        observation that followed.
        """
        b, on = self.buf, self.device
        t_steps, n = b.logprobs.shape
        flat_obs = b.obs.view(t_steps * n, -1).to(on)
        flat_actions = b.actions.view(t_steps * n, -1).to(on)
        logprobs = model.dist(flat_obs).log_prob(flat_actions).sum(-1)
        b.logprobs.copy_(logprobs.view(t_steps, n))
        b.values.copy_(model.value(flat_obs).view(t_steps, n, -1))
        b.next_values[:-1] = b.values[1:]
        b.next_values[-1] = model.value(torch.from_numpy(last_obs).to(on)).cpu()
        if cut_obs is not None:
            final_values = model.value(torch.from_numpy(cut_obs).to(on)).cpu()
            for row, (step, copy) in enumerate(cut_at):
                b.next_values[step, copy] = final_values[row]

    def _collect_pipelined(
        self, pipe: StepPipeline, model: Network, scales: np.ndarray | None
    ) -> Rollout:
        """T steps of every copy, each copy stepping as soon as its last step is back.

        The copies drift apart in time, so what a step sees must not depend on the
        order they come back in: each copy's t-th action takes the noise drawn for
        (t, copy) at the start, and the observation statistics are those of the
        rollout's start, the rollout's observations entering them at its end in
        (t, copy) order. (The lockstep path folds each step's observations in
        before normalising them; this is the one difference in what is learned.)
        Seeded runs stay reproducible, and with frozen statistics both paths give
        the same trajectories (tests/test_envs_pipelined.py).
        """
        b = self.buf
        t_steps, n = b.logprobs.shape
        if self.obs is None:
            raise RuntimeError("start() or resume() the collector before collecting")
        inv_scale = None if scales is None else 1.0 / np.asarray(scales)
        on = self.device
        # numpy views of the buffers: a few copies per arrival, where torch's indexed
        # writes cost several times more.
        obs_buf, act_buf, rew_buf = b.obs.numpy(), b.actions.numpy(), b.rewards.numpy()
        term_buf, done_buf = b.terminated.numpy(), b.done.numpy()
        noise = torch.randn(b.actions.shape).numpy()
        std = model.actor_log_std.detach().exp().cpu().numpy()
        mean_of = model.mean_function()
        normalize = self._frozen_normalize()
        low, high = self.low, self.high
        on_cpu = on.type == "cpu"
        obs_dim = self.env.obs_dim
        raw = np.zeros((t_steps, n, obs_dim))  # what the statistics take in at the end
        latest = self.obs.copy()  # each copy's current observation
        rows = np.zeros(obs_buf.shape[1:], np.float32)
        rows_t = torch.from_numpy(rows)
        t_of = np.zeros(n, dtype=np.int64)  # each copy's next step
        ends: list[tuple[int, int, Episode]] = []
        cut_at: list[tuple[int, int]] = []
        cut_obs: list[np.ndarray] = []

        def act(ids: np.ndarray) -> None:
            ids = ids[t_of[ids] < t_steps]  # a copy that has its T steps waits for the next policy
            if not len(ids):
                return
            t = t_of[ids]
            seen = latest[ids]
            obs = normalize(seen)
            # The actor runs on all N rows, each copy in its own row: a matrix product's
            # rounding can depend on how many rows it has, and a copy's action must not
            # depend on which others came back with it.
            rows[ids] = obs
            means = mean_of(rows_t) if on_cpu else mean_of(rows_t.to(on)).cpu()
            action = means.numpy()[ids] + std * noise[t, ids]
            obs_buf[t, ids] = obs
            act_buf[t, ids] = action
            raw[t, ids] = seen
            # np.clip's result, without its Python wrapper
            pipe.send_steps(ids, np.minimum(np.maximum(action, low), high))

        act(np.arange(n))
        while pipe.busy():
            got = pipe.receive()
            ids, t = got.step_ids, t_of[got.step_ids]
            if len(ids):
                rew_buf[t, ids] = got.rewards if inv_scale is None else got.rewards * inv_scale
                term_buf[t, ids] = got.terminated
                ended = got.terminated | got.truncated
                done_buf[t, ids] = ended
                # An episode is handed back exactly where a copy's step ended one, so an
                # empty list spares the checks below on most arrivals.
                if got.episodes:
                    for k in np.flatnonzero(got.truncated & ~got.terminated):
                        cut_at.append((int(t[k]), int(ids[k])))
                        cut_obs.append(got.obs[k])
                    ends.extend((int(t_of[e.env_index]), e.env_index, e) for e in got.episodes)
                t_of[ids] += 1
                latest[ids] = got.obs
                if got.episodes:
                    pipe.send_resets(ids[ended])
                    act(ids[~ended])
                else:
                    act(ids)
            if len(got.reset_ids):
                latest[got.reset_ids] = got.reset_obs
                act(got.reset_ids)
        pipe.finish_rollout(t_steps)
        if isinstance(self.obs_norm, ObsNormalizer):
            first = 1 if self.obs_counted else 0  # the start's observation was counted
            self.obs_norm.observe(raw[first:].reshape(-1, obs_dim))
        self.obs_counted = False
        self.obs = latest
        # In (t, copy) order, not arrival order: a row's rounding in a matrix product
        # can depend on where it sits among the others.
        cuts = sorted(zip(cut_at, cut_obs, strict=True), key=lambda cut: cut[0])
        final = self._normalize(np.stack([o for _, o in cuts]), update=False) if cuts else None
        last = self._normalize(latest, update=False)  # with the statistics just updated
        self._evaluate_rollout(model, last, [at for at, _ in cuts], final)
        # The lockstep path's order: by the step an episode ended in, then by copy.
        ends.sort(key=lambda end: (end[0], end[1]))
        b.episodes = [e for _, _, e in ends]
        return b
