"""User errors: one line on stderr, exit code 2, never a traceback.

Library code raises :class:`UserError` with a message that says what is wrong
and how to fix it; the command layer (:mod:`v2f_cli.commands.errors`) turns it
into that one line. This module imports nothing, so every layer may use it.
"""

from __future__ import annotations

EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class UserError(Exception):
    """A mistake the user can fix: bad input, a missing run, an unknown name."""
