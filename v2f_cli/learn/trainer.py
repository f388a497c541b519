"""The V2f-MORL training loop (paper Algorithm 3), for every method.

Read :meth:`Trainer.run` top to bottom: for each segment, the weight schedule
sets the weight (for PPO_CCS, AOLS sets W[i] inside R_i); each iteration
collects a rollout, computes the per-objective GAE once, runs PPO-Clip on the
advantages scalarized by that weight, and logs; at the segment's end the
schedule receives the measured value vector. The method is the schedule
(:mod:`v2f_cli.learn.schedule`): single-objective PPO is one segment under one
fixed weight.

Everything the loop needs to continue exactly is in :meth:`Trainer.save_checkpoint`
(the tensors and one :class:`~v2f_cli.learn.trainer_state.TrainerState`), so a
resumed seeded run continues as the uninterrupted one would have.

The replays that steer training (a segment's value for AOLS, the untrained and the
part-way members' values, the selection) are env steps too: they are counted by
purpose (:class:`~v2f_cli.registry.run_record.Replays`) into the checkpoint and
run.json. A replay changes nothing until it is done, so a stop signal drops one at
once (:mod:`v2f_cli.learn.stop`) and the checkpoint is of the state before it.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass

import numpy as np
import torch

from v2f_cli.config import TrainConfig
from v2f_cli.envs.engine import make_vector_env
from v2f_cli.envs.interface import Episode
from v2f_cli.envs.preference import preference_weights
from v2f_cli.envs.presets import EnvPreset
from v2f_cli.learn import records as rec
from v2f_cli.learn.device import resolve_device
from v2f_cli.learn.episodes import EpisodeResult, run_episodes
from v2f_cli.learn.gae import per_objective_gae
from v2f_cli.learn.methods import method_of
from v2f_cli.learn.model_spec import build_network, network_spec
from v2f_cli.learn.normalize import ObsNormalizer, PixelScaling, discounted_return_std
from v2f_cli.learn.ppo import RolloutBatch, make_optimizer, ppo_update
from v2f_cli.learn.rollout import Rollout, RolloutCollector
from v2f_cli.learn.schedule import (
    INITIAL_SNAPSHOT,
    Segment,
    warm_member_points,
    warm_snapshot,
)
from v2f_cli.learn.selection import VALUE_SEED, best_member, rank_members
from v2f_cli.learn.snapshots import Normalizer, Policy, cpu_state, save_snapshot
from v2f_cli.learn.stop import ReplayInterrupted, StopFlag
from v2f_cli.learn.trainer_state import (
    TrainerState,
    WaitingPolicy,
    load_trainer_checkpoint,
    save_trainer_checkpoint,
)
from v2f_cli.registry.checkpoints import load_checkpoint
from v2f_cli.registry.mcap_log import RunLogWriter
from v2f_cli.registry.run_record import (
    CcsMember,
    CcsPolicy,
    RefinedPolicy,
    ReplayPurpose,
    Replays,
    RunSummary,
    Status,
    Totals,
    now_iso,
)
from v2f_cli.registry.runs import RunFolder
from v2f_cli.registry.schema import SNAPSHOT

#: Scales below this share of the largest one are raised to it (an objective that
#: never moved in the first rollout would otherwise divide by zero).
SCALE_FLOOR = 1e-3


def estimate_scales(raw_rewards: torch.Tensor, done: torch.Tensor, gamma: float) -> np.ndarray:
    """Per-objective std of the discounted return over one rollout of raw rewards,
    floored at ``SCALE_FLOOR`` of the largest."""
    std = discounted_return_std(raw_rewards.double().numpy(), done.numpy(), gamma)
    return np.maximum(std, max(SCALE_FLOOR * std.max(), 1e-8))


@dataclass
class Progress:
    """What the display shows after each iteration."""

    iteration: int
    iterations: int
    phase: int
    phases: int
    objective: str
    step: int
    total_steps: int
    steps_per_second: float
    recent_returns: list[float] | None
    weight: list[float]
    delta_r: float | None


@dataclass
class TrainResult:
    status: Status  # finished | interrupted
    summary: RunSummary | None = None


class Trainer:
    def __init__(self, cfg: TrainConfig, preset: EnvPreset, folder: RunFolder):
        self.cfg, self.preset, self.folder = cfg, preset, folder
        torch.set_num_threads(cfg.torch_threads)
        torch.manual_seed(cfg.seed)
        self.gen = torch.Generator().manual_seed(cfg.seed)
        self.device = torch.device(resolve_device(cfg.device))
        self.env = make_vector_env(
            preset, cfg.num_envs, cfg.engine, cfg.engine_workers, cfg.obs, cfg.frame_stack
        )
        obs_dim = self.env.obs_dim
        act_dim = int(np.prod(self.env.single_action_space.shape))
        self.n = preset.n_objectives
        self.network = network_spec(cfg, obs_dim, act_dim, self.n)
        self.model = build_network(self.network, cfg.log_std_init).to(self.device)
        self.optimizer = make_optimizer(self.model, cfg.ppo)
        self.obs_norm: Normalizer | None = None
        if cfg.obs == "pixels":  # frames are scaled to [0, 1], not standardised
            self.obs_norm = PixelScaling()
        elif cfg.obs_norm:
            self.obs_norm = ObsNormalizer(obs_dim)
        self.collector = RolloutCollector(self.env, self.obs_norm, cfg.num_steps, self.device)
        self.scales = None if cfg.objective_scales is None else np.asarray(cfg.objective_scales)
        self.schedule = method_of(cfg.algo).schedule(cfg, preset)
        self.preference = preference_weights(preset, cfg.prefer)
        # counters (all restored on resume)
        self.iteration = 0  # iterations completed
        self.segment_index = 0  # the segment in progress
        self.segment_iteration = 0  # iterations done in that segment
        self.step = 0
        self.episodes = 0
        self.weight = np.zeros(self.n)
        self.segment_episodes: list[list[float]] = []  # raw returns, this segment
        self.last_episodes: list[list[float]] = []  # raw returns, last iteration
        self.snapshots: list[str] = []
        # The CCS member the model equals right now (saved at a segment end, not trained
        # since), so that reusing it is no switch at all.
        self.policy_source: str | None = None
        # The rollout that fixed the objective scales, before its iteration's weight
        # was known, with the seconds it took: that iteration's rollout.
        self._pending: tuple[Rollout, float] | None = None
        # S ranked under the preference when the refinement began (S does not change
        # after that), and the member it started from; None without a refinement.
        self.ranking: list[CcsMember] | None = None
        self.refined_from: str | None = None
        # warm_members joining after the phases: the part-way policies measured (and
        # saved) as the warm start went on, offered to S once the phases have ended.
        self.waiting: list[WaitingPolicy] = []
        # The last iteration trained and logged, its replays not yet played (a stop
        # dropped them), and the replays played so far, by purpose.
        self.replays_due = False
        self.replay_counts = Replays()
        self.stop = StopFlag()  # what run() is given

    # ---- Algorithm 3 ----------------------------------------------------------------

    def run(
        self,
        log: RunLogWriter,
        on_progress: Callable[[Progress], None] | None = None,
        stop: StopFlag | None = None,
    ) -> TrainResult:
        """Train to the end, or to a stop. A stop in replays drops them, and the checkpoint
        is of the state before them, so a resume plays them as the whole run did; before
        the first iteration there is none to keep (its rollout is in memory only), and
        the run starts over."""
        self.stop = StopFlag() if stop is None else stop
        try:
            return self.train(log, on_progress)
        except ReplayInterrupted:
            if self.iteration > 0:
                self.checkpoint_after(log)
            return TrainResult("interrupted")

    def train(
        self, log: RunLogWriter, on_progress: Callable[[Progress], None] | None
    ) -> TrainResult:
        if self.iteration == 0:
            self.collector.start(self.cfg.seed)
        for seg in self.segments[self.segment_index :]:
            if self.segment_iteration == 0:
                if seg.kind == "refine":
                    self.end_phases(log)  # S, its bound and the waiting policies
                self.weight = self.start_segment(seg)  # AOLS sets W[i] inside R_i
                if self.iteration == 0 and self.cfg.initial_member:
                    self.offer_initial_policy()  # S starts with the untrained policy
                if seg.kind == "refine":  # refine_share: the selected member, under --prefer
                    self.continue_from(self.refine_start())
                else:
                    self.continue_from(self.schedule.start_policy(self.weight))  # --reuse
            while self.replays_due or self.segment_iteration < seg.iterations:
                # a resumed run whose replays a stop dropped plays them first
                elapsed = None if self.replays_due else self.train_iteration(log, seg)
                segment_done = self.end_iteration(log, seg)
                last = self.iteration == self.cfg.iterations
                checkpoint = last or self.iteration % self.cfg.checkpoint_every == 0
                if checkpoint:
                    self.checkpoint_after(log)
                else:
                    log.flush()
                if on_progress is not None and elapsed is not None:
                    on_progress(self.progress(seg, elapsed))
                if self.stop() and not last:
                    if not checkpoint:
                        self.checkpoint_after(log)
                    return TrainResult("interrupted")
                if segment_done:
                    break
        return self.finish(log)

    def train_iteration(self, log: RunLogWriter, seg: Segment) -> float:
        """One iteration: a rollout, its GAE, the update, the log; its seconds. Its
        replays are due from here on."""
        rollout, rollout_seconds = self.next_rollout()  # trajectories with pi_k
        t0 = time.perf_counter()
        adv, ret = per_objective_gae(  # per-objective GAE, once per rollout
            rollout.rewards,
            rollout.values,
            rollout.next_values,
            rollout.terminated,
            rollout.done,
            self.cfg.ppo.gamma,
            self.cfg.ppo.gae_lambda,
        )
        stats = self.update(rollout, adv, ret)  # PPO-Clip on W[i].A, critics on MSE
        self.segment_iteration += 1
        self.iteration += 1
        elapsed = rollout_seconds + time.perf_counter() - t0
        self.log_iteration(log, seg, rollout.episodes, stats, elapsed)
        self.replays_due = True
        return elapsed

    def end_iteration(self, log: RunLogWriter, seg: Segment) -> bool:
        """What an iteration's replays feed: a part-way member or the segment's end (never
        both: the part-way points come before the warm start's end). Either changes the
        state only once its replays are done, so a stop in them leaves the state as the
        iteration left it. Whether the segment ended."""
        if seg.kind == "warm" and self.segment_iteration in self.warm_points(seg):
            self.offer_warm_policy(seg)  # S gets the warm start part-way
        segment_done = self.segment_iteration == seg.iterations
        if segment_done:
            self.end_segment(log, seg)  # AOLS receives the measured values
            self.segment_index += 1
            self.segment_iteration = 0
        self.replays_due = False
        return segment_done

    def replaying(self, plays: bool = True) -> AbstractContextManager[None]:
        """Around replays: a stop drops them at once (nothing, where none play)."""
        return self.stop.replays() if plays else nullcontext()

    def count_replays(self, purpose: ReplayPurpose, episodes: list[EpisodeResult]) -> None:
        """Replays that completed: into the run's count, once (a dropped one is not)."""
        self.replay_counts.add(purpose, len(episodes), sum(e.length for e in episodes))

    def start_segment(self, seg: Segment) -> np.ndarray:
        """The schedule's weight for ``seg``. Weights act on normalised objectives, so
        the very first rollout, which fixes the objective scales, is collected first."""
        if self.scales is None:
            self._pending = self.timed_rollout()
        return self.schedule.start_segment(seg, self.fixed_scales)

    def continue_from(self, snapshot: str | None) -> None:
        """Policy reuse: go on from a stored CCS member (its actor, critics and observation
        statistics) instead of the policy as it is. The optimiser starts afresh: the
        moments in it were estimated along another policy's updates."""
        if snapshot is None or snapshot == self.policy_source:
            return  # nothing to switch to, or the model is that member already
        tensors, meta = load_checkpoint(self.folder.policies / f"{snapshot}.pt", SNAPSHOT)
        self.model.load_state_dict(tensors["model"])  # onto the model's device
        if self.obs_norm is not None:
            self.obs_norm.load_state_dict(meta["obs_norm"])
        self.optimizer = make_optimizer(self.model, self.cfg.ppo)
        self.policy_source = snapshot

    def refine_start(self) -> str | None:
        """Rank S as the end of the run will (``select_by``) and return the best member,
        the one the refinement trains on; None when S is empty (go on as is)."""
        ranking, played = self.rank(self.schedule.front().members)
        self.count_replays("selection", played)
        self.ranking = ranking
        self.refined_from = best_member(self.ranking).snapshot if self.ranking else None
        return self.refined_from

    def rank(self, members: list[CcsPolicy]) -> tuple[list[CcsMember], list[EpisodeResult]]:
        """``members`` ranked for the preference, and the selection replays played (the
        caller counts them once all of its replays are done)."""
        played: list[EpisodeResult] = []
        with self.replaying(bool(members) and self.cfg.select_by == "eval"):
            ranked = rank_members(
                members,
                self.preference,
                self.preset,
                self.folder.policies,
                self.cfg.select_by,
                self.cfg.select_episodes,
                pixels=self.cfg.obs == "pixels",
                on_episode=lambda _, episode: played.append(episode),
            )
        return ranked, played

    @property
    def segments(self) -> list[Segment]:
        return self.schedule.segments

    @property
    def fixed_scales(self) -> np.ndarray:
        """The objective scales, once the first rollout has fixed them."""
        if self.scales is None:
            raise RuntimeError("the objective scales are fixed by the first rollout")
        return self.scales

    def next_rollout(self) -> tuple[Rollout, float]:
        if self._pending is not None:
            pending, self._pending = self._pending, None
            return pending
        return self.timed_rollout()

    def timed_rollout(self) -> tuple[Rollout, float]:
        t0 = time.perf_counter()
        rollout = self.collect_rollout()
        return rollout, time.perf_counter() - t0

    def collect_rollout(self) -> Rollout:
        # Inference on N rows gains nothing from more threads, and idle-spinning ones
        # would take the cores the env workers step on: the rollout runs on one.
        torch.set_num_threads(1)
        rollout = self.collector.collect(self.model, self.scales)
        if self.scales is None:  # estimate the objective scales once, then keep them frozen
            self.scales = estimate_scales(rollout.rewards, rollout.done, self.cfg.ppo.gamma)
            rollout.rewards /= torch.from_numpy(self.scales).float()
        return rollout

    def update(self, rollout: Rollout, adv: torch.Tensor, ret: torch.Tensor) -> rec.PPOStats:
        torch.set_num_threads(self.cfg.torch_threads)
        on = self.device
        batch = RolloutBatch(
            obs=rollout.obs.flatten(0, 1).to(on),
            actions=rollout.actions.flatten(0, 1).to(on),
            logprobs=rollout.logprobs.flatten().to(on),
            advantages=adv.flatten(0, 1).to(on),
            returns=ret.flatten(0, 1).to(on),
            values=rollout.values.flatten(0, 1).to(on),
        )
        weight = torch.as_tensor(self.weight, dtype=torch.float32)
        self.policy_source = None
        return ppo_update(self.model, self.optimizer, batch, weight, self.cfg.ppo, self.gen).stats

    def log_iteration(
        self,
        log: RunLogWriter,
        seg: Segment,
        episodes: list[Episode],
        stats: rec.PPOStats,
        elapsed: float,
    ) -> None:
        self.step += self.cfg.batch_size
        for ep in episodes:
            log.write(
                rec.TOPIC_EPISODE,
                rec.EpisodeRecord(
                    step=self.step,
                    env_index=ep.env_index,
                    returns=ep.returns.tolist(),
                    scalar_return=ep.scalar_return,
                    length=ep.length,
                    terminated=ep.terminated,
                ),
            )
        self.episodes += len(episodes)
        self.last_episodes = [ep.returns.tolist() for ep in episodes]
        self.segment_episodes.extend(self.last_episodes)
        log.write(
            rec.TOPIC_UPDATE,
            rec.UpdateRecord(
                **stats.model_dump(),
                step=self.step,
                iteration=self.iteration,
                phase=seg.phase,
                segment=seg.index,
                weight=self.weight.tolist(),
                steps_per_second=self.cfg.batch_size / elapsed,
                wall_seconds=elapsed,
            ),
        )
        W = self.schedule.iorm()
        if W is not None and seg.objective is not None:  # a phase's segment sets its row
            log.write(
                rec.TOPIC_IORM,
                rec.IormRecord(step=self.step, phase=seg.phase, row=seg.objective, W=W.tolist()),
            )

    def measured_value(self) -> np.ndarray | None:
        """Mean raw returns of the episodes that ended in the segment's last iteration
        (the policy as it is now); else of the whole segment; else None."""
        episodes = self.last_episodes or self.segment_episodes
        if not episodes:
            return None
        return np.mean(np.asarray(episodes), axis=0)

    def replays_values(self, seg: Segment) -> bool:
        """The segment's value for AOLS comes from replays (``value_by = "eval"``)."""
        replays = self.cfg.value_by == "eval" and method_of(self.cfg.algo).has_ccs
        return replays and seg.kind != "refine"

    def replayed_value(self, purpose: ReplayPurpose) -> np.ndarray:
        """Mean raw returns of ``value_episodes`` deterministic replays of the policy as
        it is, on seeds from ``VALUE_SEED``: what ``v2f eval`` gives its snapshot there.
        The training episodes carry the exploration noise, which costs some objectives
        (control, energy) far more than others, so they can push a member off the hull
        that its replays keep. A copy plays: the model and statistics are not touched,
        and neither is any random state the training draws from."""
        model = copy.deepcopy(self.model).to("cpu").eval()
        obs_norm = None if self.obs_norm is None else copy.deepcopy(self.obs_norm)
        if obs_norm is not None:
            obs_norm.freeze()
        policy = Policy(model, obs_norm, {"network": self.network})
        with self.replaying():
            episodes = run_episodes(self.preset, policy, self.cfg.value_episodes, VALUE_SEED)
        self.count_replays(purpose, episodes)
        return np.mean([e.returns for e in episodes], axis=0)

    def offer_initial_policy(self) -> None:
        """``initial_member``: offer S the untrained policy, valued by its replays like
        every segment (``value_by = "eval"``, which the config requires). Its mean
        actions are near zero, so on the locomotion tasks it stands: the optimum of the
        cost objectives that no weight's few phase iterations would reach from a runner.
        It is measured after the first rollout, which fixes the scales its value is
        normalised by; that rollout has already moved the observation statistics, and
        the snapshot keeps them, so it replays as measured. It explores no weight."""
        raw, value = self.measure_policy("initial")
        result = self.schedule.add_member(INITIAL_SNAPSHOT, raw, value, None)
        if result is not None and result.snapshot is not None:
            self.save_policy(INITIAL_SNAPSHOT, raw, value, "eval", trained=False)
            self.policy_source = INITIAL_SNAPSHOT  # the model is that policy as it stands

    def warm_points(self, seg: Segment) -> list[int]:
        return warm_member_points(seg.iterations, self.cfg.warm_members)

    def offer_warm_policy(self, seg: Segment) -> None:
        """``warm_members``: measure the warm start as it is, part-way, and save it, to be
        offered to S once the phases have ended (so the phases and the refinement train as
        without it; offered at once, a phase could start from it: measured, a lower
        selected return). Its replays play a copy, so the training goes on as if nothing
        had been measured."""
        name = warm_snapshot(self.warm_points(seg).index(self.segment_iteration) + 1)
        raw, value = self.measure_policy("warm")
        self.save_policy(name, raw, value, "eval")
        self.waiting.append(WaitingPolicy(name=name, raw=raw.tolist(), weight=self.weight.tolist()))

    def end_phases(self, log: RunLogWriter) -> None:
        """The phases have ended: AOLS's bound covers the whole simplex from now on (S is
        the partial CCS of all of it), and the part-way policies that waited join S.
        Again at a later segment or the finish it changes nothing."""
        self.schedule.end_phases()
        self.offer_waiting(log)

    def offer_waiting(self, log: RunLogWriter) -> None:
        """Offer S the part-way policies that waited for the phases to end, each with a
        ``/ccs`` record (``offered``) in the warm start's place; the snapshot of one that
        did not enter goes."""
        warm = self.segments[0]
        for policy in self.waiting:
            name, raw, weight = policy.name, np.asarray(policy.raw), policy.weight
            value = raw / self.fixed_scales
            result = self.schedule.add_member(name, raw, value, np.asarray(weight))
            if result is None:
                continue
            if result.snapshot is None:
                self.snapshots.remove(name)
                (self.folder.policies / f"{name}.pt").unlink(missing_ok=True)
            log.write(
                rec.TOPIC_CCS,
                rec.CcsRecord(
                    **result.summary.model_dump(),
                    step=self.step,
                    phase=warm.phase,
                    segment=warm.index,
                    episodes=self.episodes,
                    weight=weight,
                    measured=value.tolist(),
                    measured_raw=raw.tolist(),
                    measured_by="eval",
                    entered=result.snapshot is not None,
                    snapshot=result.snapshot,
                    offered=name,
                ),
            )
        self.waiting = []

    def measure_policy(self, purpose: ReplayPurpose) -> tuple[np.ndarray, np.ndarray]:
        """The policy as it is, by replays: raw values and normalised ones."""
        raw = self.replayed_value(purpose)
        return raw, raw / self.fixed_scales

    def end_segment(self, log: RunLogWriter, seg: Segment) -> None:
        training = self.measured_value()
        measured_by = "eval" if self.replays_values(seg) else "training"
        raw = self.replayed_value("values") if measured_by == "eval" else training
        self.segment_episodes = []  # after the replays: a stop in them leaves it whole
        if raw is None:  # no episode ended in the segment: nothing was measured
            return
        value = raw / self.fixed_scales
        result = self.schedule.end_segment(seg, self.weight, raw, value)
        if result is None:  # the schedule keeps no CCS
            return
        if result.snapshot is not None:  # the value entered S
            self.save_policy(result.snapshot, raw, value, measured_by)
            self.policy_source = result.snapshot
        log.write(
            rec.TOPIC_CCS,
            rec.CcsRecord(
                **result.summary.model_dump(),
                step=self.step,
                phase=seg.phase,
                segment=seg.index,
                episodes=self.episodes,
                weight=self.weight.tolist(),
                measured=value.tolist(),
                measured_raw=raw.tolist(),
                measured_by=measured_by,
                training_raw=None if training is None else training.tolist(),
                entered=result.snapshot is not None,
                snapshot=result.snapshot,
            ),
        )

    def save_policy(
        self,
        name: str,
        raw: np.ndarray | None,
        value: np.ndarray | None,
        measured_by: str = "training",
        trained: bool = True,
    ) -> None:
        meta = {
            "name": name,
            "env": self.preset.name,
            "step": self.step,
            # the weight it was trained under, None for the untrained policy
            "weight": self.weight.tolist() if trained else None,
            "objective_scales": self.fixed_scales.tolist(),
            "measured_raw": None if raw is None else raw.tolist(),
            "measured": None if value is None else value.tolist(),
            "measured_by": measured_by,
            "hidden": list(self.network["hidden"]),
        }
        save_snapshot(
            self.folder.policies / f"{name}.pt", self.model, self.obs_norm, meta, self.network
        )
        if name not in self.snapshots:
            self.snapshots.append(name)

    def progress(self, seg: Segment, elapsed: float) -> Progress:
        recent = np.mean(self.last_episodes, axis=0).tolist() if self.last_episodes else None
        front = self.schedule.front()
        return Progress(
            iteration=self.iteration,
            iterations=self.cfg.iterations,
            phase=seg.phase + 1,
            phases=self.segments[-1].phase + 1,
            objective=self.schedule.describe(seg),
            step=self.step,
            total_steps=self.cfg.iterations * self.cfg.batch_size,
            steps_per_second=self.cfg.batch_size / elapsed,
            recent_returns=recent,
            weight=self.weight.tolist(),
            delta_r=front.delta_r if front.members else None,
        )

    # ---- the end: final policy and the selected one ----------------------------------

    def finish(self, log: RunLogWriter) -> TrainResult:
        """The final policy, S ranked, the selected policy. A stop in the selection's
        replays leaves the state as after ``end_phases``: a resume comes back here."""
        self.end_phases(log)  # without a refinement, they end here
        final_raw = self.measured_value()
        self.save_policy("final", final_raw, None)
        front = self.schedule.front()
        played: list[EpisodeResult] = []
        refined: RefinedPolicy | None = None
        if self.ranking is None:
            ranked, played = self.rank(front.members)
        else:  # S was ranked as the refinement began; the refined policy is ranked now
            ranked = self.ranking
            refined, played = self.refined_policy(final_raw)
        self.count_replays("selection", played)
        selected = best_member(ranked).snapshot if ranked else "final"
        if refined is not None and (not ranked or refined.utility > best_member(ranked).utility):
            selected = refined.snapshot
        summary = RunSummary(
            selected=selected,
            preference=self.preference.tolist(),
            selected_by=(self.cfg.select_by if ranked or refined else "final policy"),
            refined=refined,
            ccs=ranked,
            snapshots=list(self.snapshots),
            W=None if front.W is None else front.W.tolist(),
            delta_max=front.delta_max,
            delta_r=front.delta_r,
            final_bound=front.bound,
        )
        return TrainResult("finished", summary)

    def refined_policy(
        self, raw: np.ndarray | None
    ) -> tuple[RefinedPolicy | None, list[EpisodeResult]]:
        """The final policy of a refinement, ranked by the rule S was ranked by (the same
        held-out replays), so the two can be compared; None if no episode measured it.
        And the replays played."""
        if raw is None:
            return None, []
        member = CcsPolicy(snapshot="final", raw=raw.tolist(), weight=self.weight.tolist())
        (ranked,), played = self.rank([member])
        steps = sum(s.iterations for s in self.segments if s.kind == "refine")
        steps *= self.cfg.batch_size
        refined = RefinedPolicy(**ranked.model_dump(), start=self.refined_from, steps=steps)
        return refined, played

    def close(self) -> None:
        """Release the environments."""
        self.env.close()

    # ---- checkpoints ----------------------------------------------------------------

    def checkpoint_after(self, log: RunLogWriter) -> None:
        """The log first: a resume keeps the records up to the checkpoint's step, so a
        checkpoint must never be ahead of the records it vouches for. The log is fsynced
        as the checkpoint is: after an OS crash the disk holds both or the log alone."""
        log.flush(durable=True)
        self.save_checkpoint()

    def save_checkpoint(self) -> None:
        tensors = {
            "model": cpu_state(self.model),
            "optimizer": self.optimizer.state_dict(),
            "torch_rng": torch.get_rng_state(),
            "minibatch_rng": self.gen.get_state(),
        }
        save_trainer_checkpoint(self.folder.last_checkpoint, tensors, self.state())
        self.record_progress()

    def state(self) -> TrainerState:
        """Everything besides the tensors that the loop needs to go on exactly."""
        return TrainerState(
            iteration=self.iteration,
            segment_index=self.segment_index,
            segment_iteration=self.segment_iteration,
            step=self.step,
            episodes=self.episodes,
            weight=self.weight.tolist(),
            scales=None if self.scales is None else self.scales.tolist(),
            obs_norm=None if self.obs_norm is None else self.obs_norm.state_dict(),
            env=self.env.get_state(),
            schedule=self.schedule.state_dict(),
            segment_episodes=self.segment_episodes,
            last_episodes=self.last_episodes,
            snapshots=self.snapshots,
            policy_source=self.policy_source,
            ranking=self.ranking,
            refined_from=self.refined_from,
            waiting=self.waiting,
            replays_due=self.replays_due,
            replays=self.replay_counts,
        )

    def record_progress(self) -> None:
        """run.json's totals as of the checkpoint just written (atomically), so `v2f runs
        list` shows how far a running, killed or failed run got."""
        if not self.folder.record_path.is_file():
            return
        record = self.folder.load()
        record.totals = self.totals(checkpoint_at=now_iso())
        self.folder.save(record)

    def totals(self, checkpoint_at: str | None) -> Totals:
        """How far the run got: its training and its replays."""
        return Totals(
            steps=self.step,
            iterations=self.iteration,
            episodes=self.episodes,
            replays=self.replay_counts.model_copy(deep=True),
            checkpoint_at=checkpoint_at,
        )

    def restore(self) -> None:
        tensors, state = load_trainer_checkpoint(self.folder.last_checkpoint)
        self.model.load_state_dict(tensors["model"])
        self.optimizer.load_state_dict(tensors["optimizer"])  # moved to the params' device
        torch.set_rng_state(tensors["torch_rng"])
        self.gen.set_state(tensors["minibatch_rng"])
        self.iteration = state.iteration
        self.segment_index = state.segment_index
        self.segment_iteration = state.segment_iteration
        self.step = state.step
        self.episodes = state.episodes
        self.weight = np.asarray(state.weight, dtype=float)
        self.scales = None if state.scales is None else np.asarray(state.scales)
        if self.obs_norm is not None:
            if state.obs_norm is None:
                raise ValueError("it holds no observation statistics")
            self.obs_norm.load_state_dict(state.obs_norm)
        self.env.set_state(state.env)
        self.collector.resume()
        self.schedule.load_state_dict(state.schedule)
        self.segment_episodes = state.segment_episodes
        self.last_episodes = state.last_episodes
        self.snapshots = state.snapshots
        self.policy_source = state.policy_source
        self.ranking = state.ranking
        self.refined_from = state.refined_from
        self.waiting = state.waiting
        self.replays_due = state.replays_due
        self.replay_counts = state.replays
