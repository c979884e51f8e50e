"""The fleet a scenario spawns: one :class:`VehicleSpec` per vehicle, named as the original names them."""

from __future__ import annotations

from dataclasses import dataclass

from skyemu.scenario.schema import CarPlayer, DronePlayer, Pad, Scenario


@dataclass(frozen=True)
class VehicleSpec:
    """One vehicle instance.

    Attributes:
        name: ``DRO%03d<group>`` or ``CAR%03d<group>`` with one global running id (``DRO001A``, ``CAR003C``).
        kind: ``"drone"`` or ``"car"``.
        player: index into ``scenario.players`` of its template.
        pad: name of the start pad.
        pos_w: start position (ENU m) of the vehicle's reference point (pad top surface centre).
        yaw_deg: start heading, degrees CCW from East.
    """

    name: str
    kind: str
    player: int
    pad: str
    pos_w: tuple[float, float, float]
    yaw_deg: float


def pads_by_name(scenario: Scenario) -> dict[str, Pad]:
    """Every pad of the (resolved) world by name."""
    return {p.name: p for p in (scenario.world.pads if scenario.world else [])}


def fleet(scenario: Scenario) -> list[VehicleSpec]:
    """Vehicles of a resolved scenario in spawn order (players in file order, pads in spawn order).

    Requires ``scenario.spawn`` and ``scenario.world`` to be filled in (see :func:`skyemu.scenario.load`).
    """
    pads = pads_by_name(scenario)
    by_group = {s.group: s for s in scenario.spawn or []}
    out: list[VehicleSpec] = []
    serial = 0
    for i, player in enumerate(scenario.players):
        sp = by_group.get(player.group)
        if sp is None:
            continue
        count = len(sp.pads) if sp.count is None else sp.count
        for k in range(count):
            serial += 1
            pad = pads[sp.pads[k]]
            prefix = "DRO" if isinstance(player, DronePlayer) else "CAR"
            kind = "drone" if isinstance(player, DronePlayer) else "car"
            assert isinstance(player, DronePlayer | CarPlayer)
            out.append(
                VehicleSpec(
                    name=f"{prefix}{serial:03d}{player.group}",
                    kind=kind,
                    player=i,
                    pad=pad.name,
                    pos_w=pad.pos,
                    yaw_deg=pad.yaw_deg,
                )
            )
    return out
