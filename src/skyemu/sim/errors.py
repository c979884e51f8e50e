"""Errors a run can raise before it starts (re-exported from :mod:`skyemu.ext.errors`)."""

from skyemu.ext.errors import SetupError

__all__ = ["SetupError"]
