"""The errors a command reports in one line on stderr, never as a traceback.

Library code raises :class:`UserError` (exit code 2) with a message that says
what is wrong and how to fix it, and :class:`StorageError` (exit code 1) when a
file v2f owns cannot be written; the command layer
(:mod:`v2f_cli.commands.errors`) turns either into that one line. This module
imports nothing, so every layer may use it.
"""

from __future__ import annotations

import errno

EXIT_FAILURE = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130

#: What to do about a failed write, by its errno.
STORAGE_FIXES = {
    errno.ENOSPC: "free some space",
    errno.EDQUOT: "free some space (the disk quota is full)",
    errno.EFBIG: "raise the file size limit (ulimit -f)",
    errno.EACCES: "make the run folder writable again",
    errno.EPERM: "make the run folder writable again",
    errno.EROFS: "remount the disk read-write",
    errno.EIO: "check the disk (an I/O error)",
}


class UserError(Exception):
    """A mistake the user can fix: bad input, a missing run, an unknown name."""


class StorageError(Exception):
    """A file v2f owns could not be written: a full disk, an I/O error, a file over the
    size limit, a permission taken away. Not the user's mistake: exit code 1."""

    def __init__(self, path: object, err: OSError):
        self.path = str(path)
        self.errno = err.errno
        self.cause = err.strerror or str(err)
        self.fix = STORAGE_FIXES.get(err.errno or 0, "fix the cause")
        super().__init__(f"cannot write {self.path}: {self.cause}")
