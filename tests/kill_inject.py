"""Run the v2f CLI and SIGKILL it at an exact moment: ``python kill_inject.py N ARGS...``.

The process kills itself right after its N-th checkpoint is written (``Trainer.
save_checkpoint`` returned), which is where a checkpoint and the log's records
must already agree. A timer-driven kill can only hit that moment by luck.
"""

from __future__ import annotations

import os
import signal
import sys


def install(nth: int) -> None:
    from v2f_cli.learn.trainer import Trainer

    real = Trainer.save_checkpoint
    seen = 0

    def save_then_die(self) -> None:
        nonlocal seen
        real(self)
        seen += 1
        if seen == nth:
            os.kill(os.getpid(), signal.SIGKILL)

    Trainer.save_checkpoint = save_then_die


if __name__ == "__main__":
    install(int(sys.argv[1]))
    from v2f_cli.cli import app

    sys.argv = ["v2f", *sys.argv[2:]]
    app()
