"""Scenario rules of the ``network`` section and its ``emulation`` part (run by :func:`.checks.check`).

Network: groups and stations named in the section exist, one 802.11 mode, a network tick not above the physics
rate, a centre that is a base station. Emulation: every ``apps[k].node`` names a vehicle (``DRO001A`` …) or a
base station; every ``groups`` key is a player group or a base-station name; the ``subnet`` holds every node;
no two nodes map to the same kernel (namespace) name (an error in emulated mode, a warning otherwise).
"""

from __future__ import annotations

import ipaddress
import math

from skyemu.net.emu.checks import kernel_name_collisions
from skyemu.scenario.errors import Problem
from skyemu.scenario.schema import Scenario


def check_network(scn: Scenario) -> tuple[list[Problem], list[Problem]]:
    """Rules that need the rest of the scenario: groups and stations named in the section exist, one 802.11
    mode, a network tick not above the physics rate, a centre that is a base station."""
    errors: list[Problem] = []
    warnings: list[Problem] = []
    net = scn.network
    if net is None:
        return errors, warnings
    groups = [p.group for p in scn.players]
    stations = [b.name for b in (scn.world.baseStations if scn.world else [])]
    for g in net.groups:
        if g not in groups:
            errors.append(
                Problem(f"network.groups.{g}", f"no player has group '{g}'; groups: {', '.join(groups)}")
            )
    for s in net.baseStations:
        if s not in stations:
            known = ", ".join(stations) or "none (add world.baseStations)"
            errors.append(Problem(f"network.baseStations.{s}", f"no base station '{s}'; stations: {known}"))
    if net.centre is not None and net.centre not in stations:
        known = ", ".join(stations) or "none (add world.baseStations)"
        errors.append(Problem("network.centre", f"no base station '{net.centre}'; stations: {known}"))
    modes = {net.vehicle_radio(g).mode for g in groups} | {net.station_radio(s).mode for s in stations}
    if len(modes) > 1:
        errors.append(
            Problem("network", f"every radio must use the same 802.11 mode, got {', '.join(sorted(modes))}")
        )
    rate = 1.0 / scn.physics.timestep
    if net.tickRate > rate + 1e-9:
        errors.append(
            Problem("network.tickRate", f"{net.tickRate:g} Hz exceeds the physics rate {rate:g} Hz; lower it")
        )
    if net.mode != "off" and not stations:
        warnings.append(
            Problem("network", "no world.baseStations: vehicles never associate (drone-to-drone links only)")
        )
    if net.compat == "mininet-wifi" and scn.world is not None and (scn.world.buildings or scn.world.city):
        warnings.append(
            Problem("network.compat", "Mininet-WiFi compatibility ignores buildings (as Mininet-WiFi does)")
        )
    if not math.isfinite(net.association.threshold):
        errors.append(Problem("network.association.threshold", "must be a finite number of dBm"))
    return errors, warnings


def node_names(scn: Scenario) -> tuple[list[str], list[str]]:
    """(vehicle names in state order, base-station names) of a resolved scenario."""
    from skyemu.scenario.fleet import fleet

    try:
        vehicles = [v.name for v in fleet(scn)]
    except Exception:  # unresolved scenario (no world / spawn yet): other rules report it
        vehicles = []
    stations = [b.name for b in (scn.world.baseStations if scn.world else [])]
    return vehicles, stations


def check_emulation(scn: Scenario) -> tuple[list[Problem], list[Problem]]:
    """Cross-field rules of ``network.emulation`` (see module docstring)."""
    errors: list[Problem] = []
    warnings: list[Problem] = []
    net = getattr(scn, "network", None)
    if net is None:
        return errors, warnings
    emu = net.emulation
    vehicles, stations = node_names(scn)
    known = vehicles + stations
    for k, app in enumerate(emu.apps):
        if vehicles and app.node not in known:
            errors.append(
                Problem(
                    f"network.emulation.apps[{k}].node",
                    f"no vehicle or base station named '{app.node}'; nodes: {', '.join(known)}",
                )
            )
    groups = sorted({p.group for p in scn.players})
    for g in emu.groups:
        if g not in groups and g not in stations:
            errors.append(
                Problem(
                    f"network.emulation.groups.{g}",
                    f"'{g}' is neither a player group ({', '.join(groups)}) nor a base station "
                    f"({', '.join(stations) or 'none'})",
                )
            )
    subnet = ipaddress.ip_network(emu.subnet, strict=False)
    if subnet.num_addresses - 2 < len(known):
        errors.append(
            Problem(
                "network.emulation.subnet",
                f"{emu.subnet} has {subnet.num_addresses - 2} host addresses for {len(known)} nodes; "
                "use a larger subnet (e.g. 10.0.0.0/16)",
            )
        )
    for path, msg in kernel_name_collisions(vehicles, stations):
        (errors if net.mode == "emu" else warnings).append(Problem(path, msg))
    if (emu.apps or emu.groups or emu.uplink or emu.pcap) and net.mode != "emu":
        warnings.append(
            Problem("network.emulation", "only used in emulated mode (network.mode 'emu' or --network emu)")
        )
    return errors, warnings
