"""Node-name rules of the emulated mode, shared by the scenario rule book
(:mod:`skyemu.scenario.checks_network`) and the run-time policy (:mod:`.policy`).

Imports only :mod:`.manifest` (namespace names); never the scenario package.
"""

from __future__ import annotations


def kernel_name_collisions(vehicles: list[str], stations: list[str]) -> list[tuple[str, str]]:
    """``(json path, message)`` for every node whose namespace name equals an earlier node's (vehicles
    first, then base stations, in scenario order)."""
    from skyemu.net.emu.manifest import netns_name

    seen: dict[str, str] = {}
    out = []
    for k, name in [(None, v) for v in vehicles] + list(enumerate(stations)):
        key = netns_name("", name)
        other = seen.get(key)
        if other is None:
            seen[key] = name
            continue
        path = f"world.baseStations[{k}].name" if k is not None else "players"
        kernel = key.removeprefix("se--")
        out.append(
            (
                path,
                f"'{name}' and '{other}' both become the emulated node name '{kernel}' (namespaces keep only "
                "letters, digits, '_', '.' and '-'); rename one of them",
            )
        )
    return out
