"""Extensions: parts of a run that plug into the tick without editing the run loop.

Sensors, logistics, the network and the viewer are extensions. An extension factory is called once per
:class:`~skyemu.sim.simulation.Simulation` (after behaviours are created, before they start) and returns an
:class:`Extension` or ``None`` when the scenario does not need it. The extension fills its slots of the tick
(:data:`skyemu.sim.tick.TICK`) with ``sim.fill(slot, fn, rate_hz)``, may add telemetry columns, writes its own
files into ``sim.run_dir`` and reports a section of ``summary.json``. It finds other extensions by contract
with ``sim.extension(Contract)`` (:mod:`skyemu.ext.contracts`), never through attributes of the simulation.
"""

from __future__ import annotations

import importlib
import importlib.util
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

if TYPE_CHECKING:
    from skyemu.sim.simulation import Simulation

#: Modules that register built-in extensions; each is imported (once, when the first simulation is made) if
#: it exists in this build.
BUILTIN_MODULES: tuple[str, ...] = (
    "skyemu.sensors.extension",
    "skyemu.behaviors.logistics.extension",
    "skyemu.net.simnet.extension",
    "skyemu.viewer.extension",
    "skyemu.sensors.navigation",
    "skyemu.interop.extension",
)

_FACTORIES: list[Callable[[Simulation], Extension | None]] = []
_loaded = False


class Extension:
    """Base class; override what you need."""

    name: ClassVar[str] = "extension"

    def __init__(self, sim: Simulation) -> None:
        self.sim = sim

    def start(self) -> None:
        """Called once after every extension exists and behaviours have started."""

    def telemetry_columns(self) -> dict[str, np.ndarray]:
        """Extra telemetry columns, each an (N,) array over vehicles, at every telemetry tick."""
        return {}

    def summary(self) -> dict[str, Any] | None:
        """A section of ``summary.json`` under :attr:`name` (None: none)."""
        return None

    def close(self) -> None:
        """Flush and close own outputs (called once, before the recorder closes; also when interrupted)."""


def register_extension(
    factory: Callable[[Simulation], Extension | None],
) -> Callable[[Simulation], Extension | None]:
    """Register a factory ``factory(sim) -> Extension | None`` (usable as a decorator)."""
    _FACTORIES.append(factory)
    return factory


def factories() -> list[Callable[[Simulation], Extension | None]]:
    """Every registered factory, built-ins first (imports :data:`BUILTIN_MODULES` on first use)."""
    global _loaded
    if not _loaded:
        _loaded = True
        for mod in BUILTIN_MODULES:
            if _exists(mod):
                importlib.import_module(mod)
    return list(_FACTORIES)


def _exists(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:  # a parent package is missing
        return False
