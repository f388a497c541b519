"""How a training run stops on Ctrl-C or SIGTERM: after the iteration, or at once in a replay.

A signal during training asks the loop to stop once the iteration in progress has
been checkpointed. A replay (a segment's value, a part-way member's, the selection)
is different: it changes no training state until it is done, so it is dropped at
once and redone on resume; on Ant with pixels one can take minutes, far beyond the
grace a scheduler gives between SIGTERM and SIGKILL.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager


class ReplayInterrupted(KeyboardInterrupt):
    """A stop came during replays (or before them, still pending): they are dropped."""


class StopFlag:
    """Ctrl-C or SIGTERM asks the loop to stop after the current iteration; a second
    Ctrl-C stops at once (the last periodic checkpoint remains). Inside
    :meth:`replays`, the first one stops at once."""

    def __init__(
        self,
        on_first: Callable[[], None] | None = None,
        on_replay: Callable[[], None] | None = None,
    ):
        self.requested = False
        self.replaying = False
        self.on_first = on_first
        self.on_replay = on_replay

    def __call__(self) -> bool:
        return self.requested

    def handle(self, signum, frame) -> None:
        if self.replaying:
            self.requested = True
            self.replaying = False  # one interruption; the unwinding is not cut again
            if self.on_replay is not None:
                self.on_replay()
            raise ReplayInterrupted
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        if self.on_first is not None:
            self.on_first()

    @contextmanager
    def replays(self) -> Iterator[None]:
        """Replays that a stop drops at once, whether it comes while they play or came
        before they began (the iteration that asked would otherwise wait for them)."""
        if self.requested:
            raise ReplayInterrupted
        self.replaying = True
        try:
            yield
        finally:
            self.replaying = False
