"""Run extensions (re-exported from :mod:`skyemu.ext.base`, where the base class and registry live)."""

from skyemu.ext.base import BUILTIN_MODULES, Extension, factories, register_extension

__all__ = ["BUILTIN_MODULES", "Extension", "factories", "register_extension"]
