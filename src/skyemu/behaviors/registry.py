"""Behaviour registry: names (the original script names among them) -> behaviour classes."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from pydantic import BaseModel

from skyemu.scenario.scripts import register_params, register_script_name

if TYPE_CHECKING:
    from skyemu.behaviors.base import Behavior

_REGISTRY: dict[str, type[Behavior]] = {}


def register(
    name: str, *aliases: str, description: str = "", params: type[BaseModel] | None = None
) -> Callable[[type[Behavior]], type[Behavior]]:
    """Class decorator: make a behaviour available under ``name`` (and ``aliases``) in ``algorithmScripts``;
    ``params`` is the pydantic model of its ``behaviorParams.<name>`` entry (available as ``self.params``).

    Example::

        @register("MyPlanner")
        class MyPlanner(Behavior):
            def update(self, t: float, dt: float) -> None: ...
    """

    def deco(cls: type[Behavior]) -> type[Behavior]:
        for n in (name, *aliases):
            _REGISTRY[n] = cls
            register_script_name("algorithmScripts", n, description or (cls.__doc__ or "").split("\n")[0])
            if params is not None:
                register_params(n, params)
        cls.name = name
        return cls

    return deco


def get(name: str) -> type[Behavior] | None:
    """The behaviour class registered as ``name``, or ``None`` (inert or unknown names)."""
    return _REGISTRY.get(name)


def known() -> list[str]:
    """Every registered behaviour name."""
    return sorted(_REGISTRY)
