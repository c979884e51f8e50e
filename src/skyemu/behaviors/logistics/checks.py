"""Scenario rules of the logistics section (registered with :func:`skyemu.scenario.checks.register_check`)."""

from __future__ import annotations

from skyemu.scenario.checks import register_check
from skyemu.scenario.errors import Problem
from skyemu.scenario.fleet import fleet
from skyemu.scenario.schema import MISSION_SCRIPTS, CarPlayer, DronePlayer, Logistics, Scenario


def _check(scn: Scenario) -> tuple[list[Problem], list[Problem]]:
    errors: list[Problem] = []
    warnings: list[Problem] = []
    lg = scn.logistics
    pads = {p.name: p for p in (scn.world.pads if scn.world else [])}
    uses = any(
        isinstance(p, DronePlayer) and any(s in MISSION_SCRIPTS for s in p.algorithmScripts)
        for p in scn.players
    )
    if lg is None:
        if uses:
            lg = Logistics()
        else:
            return errors, warnings
    for key, kind in (("pickupPads", "pickup"), ("customerPads", "customer")):
        names = getattr(lg, key)
        if names is None:
            if uses and lg.enabled and not any(p.kind == kind for p in pads.values()) and not lg.missions:
                errors.append(Problem(f"logistics.{key}", f"the world has no pad of kind '{kind}'; add one"))
            continue
        for k, n in enumerate(names):
            if n not in pads:
                errors.append(Problem(f"logistics.{key}[{k}]", f"pad '{n}' does not exist"))
    cars = _car_names(scn)
    names = [v.name for v in fleet(scn)]
    for k, m in enumerate(lg.missions):
        at = f"logistics.missions[{k}]"
        for key in ("pickup", "customer"):
            if getattr(m, key) not in pads:
                errors.append(Problem(f"{at}.{key}", f"pad '{getattr(m, key)}' does not exist"))
        if m.vehicle is not None and m.vehicle not in names:
            errors.append(Problem(f"{at}.vehicle", f"no vehicle '{m.vehicle}'; vehicles: {', '.join(names)}"))
        if m.viaTruck is not None and m.viaTruck not in cars:
            errors.append(
                Problem(
                    f"{at}.viaTruck",
                    f"'{m.viaTruck}' is not a car with roofPad; cars: {', '.join(cars) or 'none'}",
                )
            )
    if scn.logistics is not None and not uses and lg.enabled:
        warnings.append(
            Problem("logistics", "no drone runs a mission behaviour (e.g. DroneInternalLogistics)")
        )
    return errors, warnings


def _car_names(scn: Scenario) -> list[str]:
    return [
        v.name
        for v in fleet(scn)
        if v.kind == "car" and isinstance(p := scn.players[v.player], CarPlayer) and p.playerFeatures.roofPad
    ]


register_check(_check)
