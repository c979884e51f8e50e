"""One entry point for every form a scenario comes in (file path, dict, :class:`Scenario`), with warnings.

Warnings (problems that do not stop a run, e.g. a physically impossible declared endurance) are issued with
Python's :mod:`warnings` as :class:`SkyemuWarning` subclasses, so API users see them and can filter them::

    import warnings, skyemu
    warnings.simplefilter("ignore", skyemu.EnduranceWarning)
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

from skyemu.scenario.errors import Problem, ScenarioError
from skyemu.scenario.loader import from_dict, load_with_warnings
from skyemu.scenario.schema import Scenario

ScenarioSource = str | Path | dict[str, Any] | Scenario


class SkyemuWarning(UserWarning):
    """A scenario runs, but something in it is probably not what its author meant."""


class EnduranceWarning(SkyemuWarning):
    """The declared flight time cannot be reached physically (acknowledge with
    ``battery.acknowledgeEndurance: true``)."""


#: providers of endurance warnings, ``fn(scenario) -> [Problem]``, registered by the layers that can compute
#: them (:mod:`skyemu.model.energy_check`, imported with :mod:`skyemu.model`): the scenario package never
#: imports the model (layering, ``tests/unit/test_layering.py``)
_ENDURANCE_CHECKS: list[Any] = []


def register_endurance_check(fn: Any) -> Any:
    """Add ``fn(scenario) -> list[Problem]`` to the endurance warnings of :func:`scenario_warnings`."""
    if fn not in _ENDURANCE_CHECKS:
        _ENDURANCE_CHECKS.append(fn)
    return fn


def scenario_warnings(source: ScenarioSource) -> tuple[Scenario, list[tuple[type[SkyemuWarning], Problem]]]:
    """The resolved scenario and its warnings (category, problem), without issuing them.

    Raises :class:`ScenarioError` (every problem with its JSON path) for an invalid scenario.
    """
    if isinstance(source, Scenario):
        if source.world is not None and source.spawn is not None:
            scn, found = source, []
        else:  # built in code (``Scenario.model_validate``): resolve and check it as a file would be
            scn, found = from_dict(source.model_dump(mode="json", exclude_unset=True))
    elif isinstance(source, dict):
        scn, found = from_dict(source)
    elif isinstance(source, str | Path):
        scn, found = load_with_warnings(source)
    else:
        raise ScenarioError(
            [Problem("", f"a scenario is a file path, a dict or a Scenario, not {type(source).__name__}")]
        )
    out: list[tuple[type[SkyemuWarning], Problem]] = [(SkyemuWarning, w) for w in found]
    for check in _ENDURANCE_CHECKS:
        try:
            energy = check(scn)
        except Exception as e:  # a warning must never stop validation: say that it could not be computed
            energy = [Problem("", f"the energy check could not run ({type(e).__name__}: {e})")]
        out += [(EnduranceWarning, w) for w in energy]
    return scn, out


def as_scenario(source: ScenarioSource, *, warn: bool = True) -> Scenario:
    """Resolve ``source`` (path, dict or Scenario) into a ready-to-run :class:`Scenario`.

    With ``warn``, each warning is issued through :func:`warnings.warn` (category :class:`SkyemuWarning`).
    """
    scn, found = scenario_warnings(source)
    if warn:
        for category, problem in found:
            warnings.warn(str(problem), category, stacklevel=3)
    return scn
