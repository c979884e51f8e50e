"""Collisions from MuJoCo contacts: which vehicles touch what, and collision events on contact onset.

A contact of a drone with the ground or a pad at a relative speed below :data:`LANDING_SPEED` is a landing,
not a collision. Every other drone contact (building, tree, mast, object, another vehicle, or the ground at
speed) is a collision, counted once per onset of contact with that other body (each static geom counting
as its own party: the ground, a building, a tree's trunk or crown); a drone that bounces or
scrapes along the same body re-triggers only after :data:`REARM_S` s without touching it, so one crash is
one event.

A drone that MuJoCo has put to sleep (it rests on something: see :mod:`skyemu.model.world`) has no contacts
in ``MjData`` while it sleeps; it counts as in contact, and its collision pairs stay active, as they were
when it fell asleep.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np

from skyemu.model.world import GeomKind
from skyemu.sim.fastbook import contacts_quiet
from skyemu.sim.state import WorldState

LANDING_SPEED = 1.5  #: m/s; slower touchdowns on ground/pads are landings
REARM_S = 1.0  #: s a (drone, body) pair must be apart before a new contact counts as a new collision
_ASLEEP = int(mujoco.mjtSleepState.mjS_ASLEEP)


class ContactMonitor:
    """Scans ``MjData.contact`` (vectorised) at the behaviour rate.

    Attributes:
        in_contact: (D,) bool, drone touches anything.
    """

    def __init__(self, state: WorldState, emit: Callable[..., Any]) -> None:
        self.state = state
        self.emit = emit
        m = state.model
        self.kind = m.geom_kind
        self.owner = m.geom_vehicle
        self.body = state.model.mj.geom_bodyid
        self.nd = m.n_drones
        self.in_contact = np.zeros(self.nd, dtype=np.bool_)
        self.active: set[tuple[int, int]] = set()  # (drone, other body) pairs in collision
        self.last_touch: dict[tuple[int, int], float] = {}  # pair -> last time seen in contact
        self.prev_vel = np.zeros((self.nd, 3))  # velocity at the previous scan: the speed before impact

    def update(self, t: float) -> None:
        """Refresh ``in_contact`` and emit collision events for new contacts."""
        st = self.state
        if st.data.ncon == 0 and not self.active:  # nothing touches: one compiled call (no NumPy temporaries)
            contacts_quiet(st.body_awake, _ASLEEP, self.in_contact, self.prev_vel, st.vel_w)
            return
        try:
            self._scan(t)
        finally:
            self.prev_vel[:] = self.state.vel_w

    def _scan(self, t: float) -> None:
        d = self.state.data
        n = d.ncon
        asleep = self.state.asleep()
        self.in_contact[:] = asleep
        # sleeping drones keep their pairs (their contacts are not computed while asleep)
        now = {key for key in self.active if asleep[key[0]]} if asleep.any() else set()
        if n == 0:
            self.active = now
            return
        g = d.contact.geom[:n]
        kinds = self.kind[g]
        is_drone = kinds == GeomKind.DRONE
        rows = np.nonzero(is_drone.any(axis=1))[0]
        if rows.size == 0:
            self.active = now
            return
        # orient every row so column 0 is a drone geom
        swap = ~is_drone[rows, 0]
        g = g[rows]
        g[swap] = g[swap][:, ::-1]
        drone = self.owner[g[:, 0]]
        other_kind = self.kind[g[:, 1]]
        other_owner = self.owner[g[:, 1]]
        self.in_contact[drone] = True
        vel = self.prev_vel
        v_other = np.zeros((len(rows), 3))
        od = (other_owner >= 0) & (other_owner < self.nd)
        v_other[od] = vel[other_owner[od]]
        rel = np.linalg.norm(vel[drone] - v_other, axis=1)  # relative speed just before this contact
        soft = np.isin(other_kind, (GeomKind.GROUND, GeomKind.PAD)) & (rel < LANDING_SPEED)
        hits = np.nonzero(~soft)[0]
        for r in hits:
            key = (int(drone[r]), self._party(int(g[r, 1])))
            if key in now:
                continue
            now.add(key)
            if key in self.active:
                continue
            last = self.last_touch.get(key)
            if last is not None and t - last < REARM_S:  # the same crash bouncing or scraping
                continue
            self._emit(
                t,
                rows[r],
                int(drone[r]),
                int(g[r, 1]),
                int(other_kind[r]),
                int(other_owner[r]),
                float(rel[r]),
            )
        # a pair stays active while in contact at all (even softly), so one crash counts once
        for r in np.nonzero(soft)[0]:
            key = (int(drone[r]), self._party(int(g[r, 1])))
            if key in self.active:
                now.add(key)
        for key in now:
            self.last_touch[key] = t
        self.active = now

    def _party(self, geom: int) -> int:
        """Identity of the other party of a contact: its body, or for static geoms (all on the world body:
        ground, each building, tree part, pad, mast) the geom itself (encoded as −1 − geom)."""
        b = int(self.body[geom])
        return b if b != 0 else -1 - geom

    def _emit(self, t: float, row: int, drone: int, geom: int, kind: int, owner: int, rel: float) -> None:
        st = self.state
        names = st.model.names
        self.state.collisions[drone] += 1
        other = names[owner] if owner >= 0 else (st.model.mj.geom(geom).name or GeomKind(kind).name.lower())
        if owner >= 0 and owner < st.model.n_drones:
            st.collisions[owner] += 1
        pos = st.data.contact.pos[row]
        self.emit(
            "collision",
            vehicle=names[drone],
            other=other,
            other_kind=GeomKind(kind).name.lower(),
            pos=[round(float(x), 3) for x in pos],
            rel_speed=round(rel, 3),
        )
