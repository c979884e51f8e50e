"""Units, frames and meanings of every column the run writes to Parquet, stored as Parquet field metadata.

Each field of ``telemetry.parquet``, ``network.parquet`` and ``network_messages.parquet`` carries the keys
``unit`` (SI symbol, ``1`` for counts and ratios, empty for text), ``frame`` (``ENU world``, ``FLU body`` or
empty) and ``description``; read them with ``pyarrow.parquet.read_schema(f).field("x").metadata``.
docs/outputs.md lists the same table.
"""

from __future__ import annotations

import pyarrow as pa

from skyemu.model.airframe import MAX_ROTORS

Meta = tuple[str, str, str]  #: (unit, frame, description)

_W, _B = "ENU world", "FLU body"

TELEMETRY: dict[str, Meta] = {
    "t": ("s", "", "simulation time since the start of the run"),
    "vehicle": ("", "", "vehicle name"),
    "kind": ("", "", "drone or car"),
    "x": ("m", _W, "position east"),
    "y": ("m", _W, "position north"),
    "z": ("m", _W, "position up, above z = 0 (the ground)"),
    "altitude_agl": ("m", _W, "height above the surface below (the roof of a building, else the ground)"),
    "vx": ("m/s", _W, "velocity east"),
    "vy": ("m/s", _W, "velocity north"),
    "vz": ("m/s", _W, "velocity up"),
    "speed": ("m/s", _W, "speed |v|"),
    "qw": ("1", "body to world", "orientation quaternion, scalar part (w, x, y, z as MuJoCo)"),
    "qx": ("1", "body to world", "orientation quaternion, x"),
    "qy": ("1", "body to world", "orientation quaternion, y"),
    "qz": ("1", "body to world", "orientation quaternion, z"),
    "roll_deg": ("deg", _W, "roll (ZYX Euler angles of the quaternion)"),
    "pitch_deg": ("deg", _W, "pitch (ZYX Euler)"),
    "yaw_deg": ("deg", _W, "yaw, counter-clockwise from east (ZYX Euler)"),
    "omega_b_x": ("rad/s", _B, "body rate about forward (roll rate); NaN for cars"),
    "omega_b_y": ("rad/s", _B, "body rate about left (pitch rate); NaN for cars"),
    "omega_b_z": ("rad/s", _B, "body rate about up (yaw rate); NaN for cars"),
    "battery_pct": ("%", "", "state of charge"),
    "battery_v": ("V", "", "battery terminal voltage (drones; NaN for cars)"),
    "power_w": ("W", "", "electrical power drawn"),
    "target_x": ("m", _W, "target position east (what the controller chases)"),
    "target_y": ("m", _W, "target position north"),
    "target_z": ("m", _W, "target position up"),
    "payload_kg": ("kg", "", "mass of the package carried (NaN for cars)"),
    "thrust_n": ("N", _B, "total rotor thrust along body up; NaN for cars"),
    "task": ("", "", "task label (state of the vehicle's state machine)"),
    "collisions": ("1", "", "collisions so far"),
    "armed": ("", "", "motors enabled (drones)"),
    "rssi_dbm": ("dBm", "", "RSSI to the serving base station (the best one when not associated)"),
    "serving_bs": ("", "", "serving base station name; empty when not associated"),
    "lidar_nearest_m": ("m", "", "nearest LiDAR return of the last scan"),
    "lat": ("deg", "WGS84", "latitude of the position (world.geoOrigin)"),
    "lon": ("deg", "WGS84", "longitude of the position (world.geoOrigin)"),
    "alt_msl": ("m", "WGS84", "altitude above mean sea level"),
    "mavlink_mode": ("", "", "PX4 custom mode of the MAVLink vehicle; 0 while the scenario flies it"),
    "mavlink_armed": ("", "", "armed as the MAVLink vehicle reports it"),
}
for _k in range(MAX_ROTORS):  # rotor k < max(4, the fleet's largest rotor count) is written
    TELEMETRY[f"rotor_speed_{_k}"] = ("rad/s", "", f"speed of rotor {_k} (NaN for cars / absent rotors)")
    TELEMETRY[f"thrust_{_k}"] = ("N", _B, f"thrust of rotor {_k} (NaN for cars / absent rotors)")

NETWORK: dict[str, Meta] = {
    "t": ("s", "", "simulation time of the network tick (same clock and grid as telemetry)"),
    "node": ("", "", "vehicle name"),
    "rssi_dbm": ("dBm", "", "RSSI from the serving base station (the best one when not associated)"),
    "snr_db": ("dB", "", "signal-to-noise ratio of the same link"),
    "serving_bs": ("", "", "serving base station name; empty when not associated"),
    "serving_index": ("1", "", "serving base station index in world.baseStations; -1 when none"),
    "rate_mbit_s": ("Mbit/s", "", "802.11 data rate the link would use; 0 when not associated"),
    "connected": ("", "", "associated to a base station"),
    "distance_m": ("m", _W, "distance to the serving (else best) base station antenna"),
    "los": ("", "", "line of sight to that antenna (no building in between)"),
}

MESSAGES: dict[str, Meta] = {
    "msg": ("1", "", "message id (one per send; broadcasts have one row per receiver)"),
    "src": ("", "", "sending node"),
    "dst": ("", "", "destination node (receiver for broadcasts; 'gateway' when never resolved)"),
    "port": ("1", "", "application port"),
    "size_bytes": ("B", "", "frame size with headers"),
    "sent_t": ("s", "", "simulation time it was sent"),
    "recv_t": ("s", "", "simulation time it arrived; NaN when lost or in flight"),
    "attempts": ("1", "", "MAC transmission attempts"),
    "lost_reason": ("", "", "'' delivered; not_associated, retries_exhausted, queue_full, per, in_flight"),
    "distance_m": ("m", _W, "first air hop distance; nearest station when it never reached the air"),
    "broadcast": ("", "", "row of a broadcast (one per receiver)"),
}


def with_units(table: pa.Table, meta: dict[str, Meta]) -> pa.Table:
    """``table`` with ``unit`` / ``frame`` / ``description`` metadata on each field named in ``meta``."""
    fields = []
    for f in table.schema:
        m = meta.get(f.name)
        if m is not None:
            f = f.with_metadata({"unit": m[0], "frame": m[1], "description": m[2]})
        fields.append(f)
    return table.cast(pa.schema(fields, metadata=table.schema.metadata))
