"""Run the v2f CLI with a disk that fails: ``python fault_inject.py PATTERN N BYTES ARGS...``.

The N-th file opened for writing whose path contains PATTERN accepts BYTES bytes,
then every further write to it raises ``OSError(ENOSPC)``, as a full disk does
(``$V2F_FAULT_ERRNO``, e.g. ``EIO``, picks another error). Every other file
writes normally. This needs no special filesystem, so CI can run it.
"""

from __future__ import annotations

import builtins
import errno
import os
import sys

_real_open = builtins.open


class FullDiskFile:
    """A file that takes ``room`` more bytes, then fails like a full disk."""

    def __init__(self, inner, room: int, code: int):
        self._inner = inner
        self._room = room
        self._code = code

    def write(self, data):
        if len(data) > self._room:
            self._room = 0
            raise OSError(self._code, os.strerror(self._code))
        self._room -= len(data)
        return self._inner.write(data)

    def __getattr__(self, name):
        return getattr(self._inner, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._inner.close()


def install(pattern: str, nth: int, room: int) -> None:
    code = getattr(errno, os.environ.get("V2F_FAULT_ERRNO", "ENOSPC"))
    seen = 0

    def fake_open(file, mode="r", *args, **kwargs):
        nonlocal seen
        handle = _real_open(file, mode, *args, **kwargs)
        if any(c in mode for c in "wax+") and pattern in os.fspath(file):
            seen += 1
            if seen == nth:
                return FullDiskFile(handle, room, code)
        return handle

    builtins.open = fake_open


if __name__ == "__main__":
    pattern, nth, room = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    install(pattern, nth, room)
    from v2f_cli.cli import app

    sys.argv = ["v2f", *sys.argv[4:]]
    app()
