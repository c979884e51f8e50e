"""Errors a run can raise before it starts, for reasons the user can fix (exit status 2 in the CLI)."""

from __future__ import annotations


class SetupError(RuntimeError):
    """A run cannot start as asked (e.g. emulated network without root, viewer port in use).

    The message names the problem and the fix. Whoever raises it must first undo what it created.
    """
