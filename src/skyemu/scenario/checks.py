"""Cross-field rules of a scenario: every problem is collected with its JSON path, none stops the others."""

from __future__ import annotations

import math
from collections.abc import Callable

from pydantic import ValidationError

from skyemu.scenario import scripts
from skyemu.scenario.checks_network import check_emulation, check_network
from skyemu.scenario.city import generate_city
from skyemu.scenario.errors import Problem, json_path
from skyemu.scenario.schema import CarPlayer, DronePlayer, G, Scenario

#: Prefabs of the original project; sensors exist only on prefabs whose name says so.
KNOWN_PREFABS = (
    "prefabDrone1Camera",
    "prefabDrone1Lidar",
    "prefabDrone1CameraLidar",
    "prefabDrone2Camera",
    "prefabDrone2Lidar",
    "prefabDrone2CameraLidar",
    "prefabTruckBlue",
)

_SCRIPT_KEYS: tuple[scripts.ScriptKey, ...] = ("dynamicScripts", "algorithmScripts", "otherInternalScripts")


def check(scn: Scenario) -> tuple[list[Problem], list[Problem]]:
    """All problems (errors) and warnings of a *resolved* scenario."""
    errors: list[Problem] = []
    warnings: list[Problem] = []
    _check_players(scn, errors, warnings)
    _check_physics(scn, errors)
    _check_behaviors(scn, errors)
    structural: list[Problem] = []  # problems that make the fleet impossible to build
    _check_world(scn, structural)
    _check_spawn(scn, structural)
    errors += structural
    if structural:  # the rules below build the fleet: report these first
        return errors, warnings
    from skyemu.scenario.work import check_work  # work limits: vehicles, rays, steps

    for fn in (check_work, check_network, check_emulation, *_EXTRA_CHECKS):
        try:
            e, w = fn(scn)
        except Exception as exc:  # a rule must never crash validation: report it as a problem instead
            e, w = [Problem("", f"internal error in check {fn.__module__}.{fn.__name__}: {exc!r}")], []
        errors += e
        warnings += w
    return errors, warnings


def _check_players(scn: Scenario, errors: list[Problem], warnings: list[Problem]) -> None:
    groups: dict[str, int] = {}
    for i, p in enumerate(scn.players):
        at = f"players[{i}]"
        if p.group in groups:
            errors.append(
                Problem(f"{at}.group", f"group '{p.group}' is already used by players[{groups[p.group]}]")
            )
        groups.setdefault(p.group, i)
        if p.prefabName not in KNOWN_PREFABS:
            errors.append(
                Problem(
                    f"{at}.prefabName", f"unknown prefab '{p.prefabName}'; known: {', '.join(KNOWN_PREFABS)}"
                )
            )
        if isinstance(p, DronePlayer) and p.prefabName == "prefabTruckBlue":
            errors.append(Problem(f"{at}.prefabName", 'prefabTruckBlue is a car prefab; set "type": "Car"'))
        if isinstance(p, CarPlayer) and p.prefabName.startswith("prefabDrone"):
            errors.append(Problem(f"{at}.prefabName", f"{p.prefabName} is a drone prefab but type is Car"))
        for key in _SCRIPT_KEYS:
            for k, name in enumerate(getattr(p, key)):
                if scripts.describe(key, name) is None:
                    errors.append(
                        Problem(
                            f"{at}.{key}[{k}]",
                            f"unknown script '{name}'; known: {', '.join(scripts.known_names(key))}",
                        )
                    )
        for key, feat in (
            ("lidar", p.lidarFeatures),
            ("depthCamera", p.depthCameraFeatures),
            ("communication", p.communicationFeatures),
        ):
            if feat is not None and scripts.describe(key, feat.scriptName) is None:  # type: ignore[arg-type]
                errors.append(
                    Problem(
                        f"{at}.{key}Features.scriptName",
                        f"unknown script '{feat.scriptName}'; known: {', '.join(scripts.known_names(key))}",  # type: ignore[arg-type]
                    )
                )
        if isinstance(p, DronePlayer):
            f = p.playerFeatures
            weight = f.unladenWeight * G
            if f.max_thrust() <= weight:
                errors.append(
                    Problem(
                        f"{at}.playerFeatures.maxThrust",
                        f"{_num(f.max_thrust())} N cannot lift {_num(f.unladenWeight)} kg "
                        f"(needs > {weight:.1f} N)",
                    )
                )
            elif f.max_thrust() < 1.3 * weight:
                warnings.append(
                    Problem(
                        f"{at}.playerFeatures.maxThrust",
                        f"thrust-to-weight {f.max_thrust() / weight:.2f} leaves little margin for control "
                        "(1.5 or more is usual)",
                    )
                )
            p_hover = f.maxBatteryCapacity / 1000 * f.batteryVoltage * 3600 / (f.approxMaxFlightTime * 60)
            if f.avionicsPower >= p_hover:
                errors.append(
                    Problem(
                        f"{at}.playerFeatures.avionicsPower",
                        f"{_num(f.avionicsPower)} W is at least the whole hover budget {p_hover:.1f} W of "
                        "the battery (capacity × voltage / approxMaxFlightTime); lower it",
                    )
                )
            if "DronePIDControlled" not in p.algorithmScripts and p.algorithmScripts:
                warnings.append(
                    Problem(f"{at}.algorithmScripts", "no DronePIDControlled: the drone's motors stay off")
                )
            if p.lidarFeatures is not None and "Lidar" not in p.prefabName:
                warnings.append(
                    Problem(f"{at}.lidarFeatures", f"{p.prefabName} has no LiDAR holder; ignored")
                )
            if p.depthCameraFeatures is not None and "Camera" not in p.prefabName:
                warnings.append(
                    Problem(f"{at}.depthCameraFeatures", f"{p.prefabName} has no camera holder; ignored")
                )


def _check_physics(scn: Scenario, errors: list[Problem]) -> None:
    rate = 1.0 / scn.physics.timestep
    for key in ("controlRate", "behaviorRate", "telemetryRate"):
        r = getattr(scn.physics, key)
        ratio = rate / r
        if r > rate + 1e-9 or abs(ratio - round(ratio)) > 1e-6:
            errors.append(
                Problem(
                    f"physics.{key}",
                    f"{_num(r)} Hz does not divide the physics rate {_num(rate)} Hz "
                    f"(timestep {scn.physics.timestep} s); use {_divisors_hint(rate)}",
                )
            )


def _divisors_hint(rate: float) -> str:
    n = round(rate)
    ds = [d for d in range(1, n + 1) if n % d == 0]
    return "a rate of " + ", ".join(_num(n / d) for d in ds[:6]) + " … Hz"


def _check_world(scn: Scenario, errors: list[Problem]) -> None:
    w = scn.world
    if w is None:
        return
    seen: dict[str, str] = {}
    for kind, items in (("pads", w.pads), ("baseStations", w.baseStations)):
        for i, item in enumerate(items):
            if item.name in seen:
                errors.append(
                    Problem(f"world.{kind}[{i}].name", f"'{item.name}' is already used by {seen[item.name]}")
                )
            seen.setdefault(item.name, f"world.{kind}[{i}]")
    boxes = [(f"world.buildings[{i}]", b) for i, b in enumerate(w.buildings)]
    if w.city is not None:
        boxes += [("world.city", b) for b in generate_city(w.city).buildings]
    import numpy as np

    from skyemu.scenario.footprints import Footprints

    # only pads below some roof over them can be inside a building (grid index: O(pads + buildings))
    roof = Footprints([b for _, b in boxes]).roof_m(np.array([p.pos[:2] for p in w.pads]).reshape(-1, 2))
    for i, pad in enumerate(w.pads):
        if roof[i] <= pad.pos[2] + 0.05:
            continue
        for where, b in boxes:
            if (
                _inside_footprint(pad.pos[0], pad.pos[1], b.center, b.size, b.yaw_deg)
                and pad.pos[2] < b.size[2] - 0.05
            ):
                errors.append(
                    Problem(
                        f"world.pads[{i}].pos",
                        f"pad '{pad.name}' at z = {_num(pad.pos[2])} m is inside {b.name or where} "
                        f"(roof at {b.size[2]:.2f} m); put it on the roof or move it",
                    )
                )
                break


def _inside_footprint(
    x: float, y: float, c: tuple[float, float], s: tuple[float, float, float], yaw_deg: float
) -> bool:
    a = math.radians(yaw_deg)
    dx, dy = x - c[0], y - c[1]
    u = math.cos(a) * dx + math.sin(a) * dy
    v = -math.sin(a) * dx + math.cos(a) * dy
    return abs(u) < s[0] / 2 and abs(v) < s[1] / 2


def _check_spawn(scn: Scenario, errors: list[Problem]) -> None:
    pads = {p.name: p for p in (scn.world.pads if scn.world else [])}
    groups = {p.group for p in scn.players}
    known_groups, known_pads = _listing(groups), _listing(pads) or "none (add world.pads)"
    used: dict[str, str] = {}
    for i, sp in enumerate(scn.spawn or []):
        at = f"spawn[{i}]"
        if sp.group not in groups:
            errors.append(Problem(f"{at}.group", f"no player has group '{sp.group}'; groups: {known_groups}"))
        for k, name in enumerate(sp.pads):
            if name not in pads:
                errors.append(Problem(f"{at}.pads[{k}]", f"pad '{name}' does not exist; pads: {known_pads}"))
            elif name in used:
                errors.append(
                    Problem(f"{at}.pads[{k}]", f"pad '{name}' is already a start pad of {used[name]}")
                )
            used.setdefault(name, at)
        if sp.count is not None and sp.count > len(sp.pads):
            errors.append(
                Problem(
                    f"{at}.count", f"{sp.count} vehicles need {sp.count} pads but {len(sp.pads)} are listed"
                )
            )


def _check_behaviors(scn: Scenario, errors: list[Problem]) -> None:
    pads = {p.name for p in (scn.world.pads if scn.world else [])}
    known_pads = _listing(pads) or "none"
    for i, p in enumerate(scn.players):
        at = f"players[{i}]"
        for name in p.behaviorParams:
            where = f"{at}.behaviorParams.{name}"
            if name not in p.algorithmScripts:
                errors.append(Problem(where, f"parameters given but '{name}' is not in algorithmScripts"))
                continue
            if scripts.params_model(name) is None:
                errors.append(Problem(where, f"'{name}' takes no parameters"))
        for name in p.algorithmScripts:
            model = scripts.params_model(name)
            if model is None:
                continue
            try:
                params = model.model_validate(p.behaviorParams.get(name, {}))
            except ValidationError as e:
                for err in e.errors():
                    loc = json_path(err["loc"])
                    msg = "required key is missing" if err["type"] == "missing" else err["msg"]
                    msg = msg.removeprefix("Value error, ")
                    errors.append(Problem(f"{at}.behaviorParams.{name}" + (f".{loc}" if loc else ""), msg))
                continue
            for k, mv in enumerate(getattr(params, "moves", None) or []):
                if getattr(mv, "pad", None) is not None and mv.pad not in pads:
                    errors.append(
                        Problem(
                            f"{at}.behaviorParams.{name}.moves[{k}].pad",
                            f"pad '{mv.pad}' does not exist; pads: {known_pads}",
                        )
                    )


#: further rules registered by other packages: fn(scenario) -> (errors, warnings)
_EXTRA_CHECKS: list[Callable[[Scenario], tuple[list[Problem], list[Problem]]]] = []


def register_check(fn: Callable[[Scenario], tuple[list[Problem], list[Problem]]]) -> None:
    """Add a cross-field rule run by :func:`check` on every resolved scenario."""
    _EXTRA_CHECKS.append(fn)


def _listing(names: object, most: int = 12) -> str:
    """``a, b, c, … (N in all)``: the first ``most`` of ``names``, sorted (short messages for big files)."""
    items = sorted(names)  # type: ignore[call-overload]
    head = ", ".join(items[:most])
    return head + (f", … ({len(items)} in all)" if len(items) > most else "")


def _num(x: float) -> str:
    """Format a number as a person would write it (90, 137.3)."""
    return f"{x:g}"
