"""Bounds of what a scenario may ask for: physical ranges of quantities and work limits of a run.

Two kinds of bound live here:

* :func:`quantity` — a finite float within the range a real airframe, world, radio or rate can have (the
  allowed range and unit are in the error message), used by the schema for every physical quantity;
* work limits — what this machine can do in a sensible time: vehicles, rays per simulated second, physics
  steps; a file above them is refused with the limit in the message rather than running for days.

And the limits of the JSON document itself (size, nesting, digits), checked by the loader before the schema.
"""

from __future__ import annotations

import math
from typing import Annotated, Any

from pydantic import AfterValidator, Field

# --------------------------------------------------------------------------------- the JSON document
MAX_FILE_BYTES = 32 * 1024 * 1024  #: a scenario file larger than this is refused (32 MiB)
MAX_DEPTH = 32  #: deepest nesting of objects/arrays (the schema itself needs 7)
MAX_NUMBER_DIGITS = 40  #: digits of one integer literal (a 64-bit seed has 20)

# --------------------------------------------------------------------------------- work limits
MAX_VEHICLES = 10_000  #: vehicles in one run (contacts, the N² channel and MuJoCo compile time grow with it)
MAX_PLAYERS = 1000  #: entries of ``players``
MAX_LIST = 100_000  #: entries of any list of world items (buildings, trees, pads, objects, moves, …)
MAX_RAYS_PER_S = 2.0e7  #: LiDAR rays per simulated second over the whole fleet (≈ 10 s of one core each)
MAX_VEHICLE_STEPS = 1.0e10  #: vehicles × physics steps of a run (≈ 3 h at 10⁶ vehicle-steps per second)
MAX_CITY_BUILDINGS = 20_000  #: buildings a procedural city may generate
MAX_CITY_TREES = 50_000  #: trees a procedural city may generate

# --------------------------------------------------------------------------------- coordinates
COORD_M = 1.0e6  #: |x|, |y| of any position in the world, m (a 2000 km square)
HEIGHT_M = 1.0e5  #: |z| of any position, m (100 km)
SPEED_M_S = 343.0  #: speeds: the speed of sound
ANGLE_DEG = 3600.0  #: |yaw| and other free angles, degrees (ten turns)
TIME_S = 1.0e7  #: times and durations inside a run, s (116 days)
SEED_MAX = 2**64 - 1  #: largest seed (numpy SeedSequence accepts any non-negative integer; we keep 64 bits)


def _fmt(x: float) -> str:
    return f"{x:g}"


def describe_range(lo: float, hi: float, unit: str, lo_open: bool, hi_open: bool) -> str:
    """Human text of a range, e.g. ``> 0 and ≤ 1000 kg``."""
    unit = f" {unit}" if unit else ""
    left = f"> {_fmt(lo)}" if lo_open else f"≥ {_fmt(lo)}"
    right = f"< {_fmt(hi)}" if hi_open else f"≤ {_fmt(hi)}"
    return f"{left} and {right}{unit}"


def _checker(lo: float, hi: float, unit: str, lo_open: bool, hi_open: bool):
    text = describe_range(lo, hi, unit, lo_open, hi_open)

    def check(x: float) -> float:
        if not math.isfinite(x):
            raise ValueError(f"must be a finite number {text} (got {x})")
        below = x <= lo if lo_open else x < lo
        above = x >= hi if hi_open else x > hi
        if below or above:
            raise ValueError(f"must be {text} (got {_fmt(x)})")
        return x

    return check


def quantity(lo: float, hi: float, unit: str = "", *, lo_open: bool = False, hi_open: bool = False) -> Any:
    """A finite float type within ``[lo, hi]`` (``lo_open`` / ``hi_open`` exclude the bound), ``unit`` for the
    message. The JSON schema keeps ``minimum`` / ``maximum`` (or the exclusive forms)."""
    extra: dict[str, float | str] = {
        ("exclusiveMinimum" if lo_open else "minimum"): lo,
        ("exclusiveMaximum" if hi_open else "maximum"): hi,
    }
    if unit:
        extra["unit"] = unit
    return Annotated[
        float,
        Field(allow_inf_nan=True, json_schema_extra=extra),  # the checker names the range for inf/NaN too
        AfterValidator(_checker(lo, hi, unit, lo_open, hi_open)),
    ]


def integer(lo: int, hi: int, unit: str = "") -> Any:
    """An int type within ``[lo, hi]`` with the range in the message."""

    def check(x: int) -> int:
        if not lo <= x <= hi:
            raise ValueError(f"must be an integer ≥ {lo} and ≤ {hi}{' ' + unit if unit else ''} (got {x})")
        return x

    return Annotated[int, Field(json_schema_extra={"minimum": lo, "maximum": hi}), AfterValidator(check)]


# Common quantities of the schema ------------------------------------------------------------------------
X = quantity(-COORD_M, COORD_M, "m")  #: a horizontal coordinate
Z = quantity(-HEIGHT_M, HEIGHT_M, "m")  #: a vertical coordinate
Yaw = quantity(-ANGLE_DEG, ANGLE_DEG, "deg")
Pos2 = tuple[X, X]  # type: ignore[valid-type]
Pos3 = tuple[X, X, Z]  # type: ignore[valid-type]
Offset3 = tuple[  # type: ignore[valid-type]
    quantity(-100, 100, "m"), quantity(-100, 100, "m"), quantity(-100, 100, "m")
]
Time = quantity(0, TIME_S, "s")
Speed = quantity(0, SPEED_M_S, "m/s", lo_open=True)
Percent = quantity(0, 100, "%")
Seed = integer(0, SEED_MAX)
