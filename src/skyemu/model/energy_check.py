"""Warnings when a drone's declared endurance is not what physics gives (original parameters often are not).

Example: the original's 14 kg drone with 3000 mAh × 11.1 V = 33.3 Wh and 20 min declares 99.9 W of hover
power, but its rotors need about 1.96 kW (935 W of ideal induced power, rotor radius 0.31 m, plus the induced
correction and the blade profile power): the calibrated "efficiency" then exceeds 1 and acts as an empirical
scale.
"""

from __future__ import annotations

from skyemu.model.airframe import airframe, energy_report
from skyemu.scenario.errors import Problem
from skyemu.scenario.schema import DronePlayer, Scenario
from skyemu.scenario.source import register_endurance_check


@register_endurance_check
def energy_warnings(scn: Scenario) -> list[Problem]:
    """One warning per drone group whose calibrated efficiency is not physical (> 1)."""
    out: list[Problem] = []
    if scn.battery.acknowledgeEndurance:
        return out
    ph = scn.physics
    for i, p in enumerate(scn.players):
        if not isinstance(p, DronePlayer):
            continue
        f = p.playerFeatures
        rep = energy_report(f, airframe(f, ph.airDensity), scn.battery, ph.gravity, ph.airDensity)
        own = f.battery.model if f.battery is not None else None
        if (own or scn.battery.model) != "calibrated":
            continue  # physical endurance asked for: nothing to compare
        if rep.implied_efficiency > 1.0:
            out.append(
                Problem(
                    f"players[{i}].playerFeatures",
                    f"{f.maxBatteryCapacity:g} mAh × {f.batteryVoltage:g} V for "
                    f"{f.approxMaxFlightTime:g} min of "
                    f"hover means {rep.hover_electrical_w:.1f} W, but lifting {f.unladenWeight:g} kg needs "
                    f"{rep.hover_ideal_w:.0f} W of rotor power (induced + profile): implied efficiency "
                    f"{rep.implied_efficiency:.2f} (physical ≤ ~0.9). Keeping the declared endurance; "
                    f"physics (efficiency {scn.battery.efficiency:g}) would give "
                    f'{rep.physical_endurance_min:.1f} min — set battery.model to "physical" for that, '
                    "or battery.acknowledgeEndurance to true to keep it without this warning",
                )
            )
    return out
