"""Read a scenario file, validate it, fill in every default (world, spawn) and report all problems at once.

Nothing but :class:`ScenarioError` leaves this module for a bad input: the document is checked as JSON first
(size, nesting, NaN / Infinity, huge integers, invalid Unicode), then against the schema, then by the
cross-field rules (only on a structurally valid document).
"""

from __future__ import annotations

import importlib
import json
import math
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from skyemu.scenario.checks import check
from skyemu.scenario.errors import Problem, ScenarioError, json_path
from skyemu.scenario.limits import MAX_DEPTH, MAX_FILE_BYTES, MAX_NUMBER_DIGITS
from skyemu.scenario.schema import PLAYER_TAGS, Building, Pad, Scenario, SpawnGroup, Tree, World


def load(path: str | Path) -> Scenario:
    """Load and validate a scenario file; raise :class:`ScenarioError` listing every problem."""
    scn, _ = load_with_warnings(path)
    return scn


def load_with_warnings(path: str | Path) -> tuple[Scenario, list[Problem]]:
    """Like :func:`load`, also returning the warnings (problems that do not stop a run)."""
    p = Path(path)
    try:
        if not p.is_file():
            raise ScenarioError([Problem("", f"no such scenario file: {p}")], source=str(p))
        size = p.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ScenarioError(
                [Problem("", f"the file has {size} bytes; a scenario has at most {MAX_FILE_BYTES}")], str(p)
            )
        text = p.read_bytes().decode("utf-8")
    except UnicodeDecodeError as e:
        raise ScenarioError([Problem("", f"not a UTF-8 text file ({e.reason})")], source=str(p)) from None
    except OSError as e:
        raise ScenarioError([Problem("", f"cannot read the file: {e.strerror or e}")], str(p)) from None
    data = parse_json(text, source=str(p))
    if isinstance(data, dict) and "name" not in data:
        data = {**data, "name": p.stem[:200] or "scenario"}
    return from_dict(data, source=str(p), _document_checked=True)


class _BigNumber:
    """Stands for an integer literal with too many digits (reported with its JSON path)."""

    def __init__(self, digits: int) -> None:
        self.digits = digits


def _parse_int(text: str) -> int | _BigNumber:
    digits = len(text.lstrip("-"))
    return int(text) if digits <= MAX_NUMBER_DIGITS else _BigNumber(digits)


def parse_json(text: str, source: str | None = None) -> Any:
    """Parse a scenario document; raise :class:`ScenarioError` for anything that is not plain, bounded JSON.

    Refused with their JSON path: ``NaN`` / ``Infinity`` literals and numbers that overflow a float,
    integers of more than :data:`~skyemu.scenario.limits.MAX_NUMBER_DIGITS` digits, strings with lone
    surrogates, nesting deeper than :data:`~skyemu.scenario.limits.MAX_DEPTH`.
    """
    try:
        data = json.loads(text, parse_int=_parse_int)
    except json.JSONDecodeError as e:
        raise ScenarioError(
            [Problem("", f"invalid JSON at line {e.lineno} column {e.colno}: {e.msg}")], source
        ) from None
    except RecursionError:
        raise ScenarioError(
            [Problem("", f"the JSON is nested too deeply; a scenario nests at most {MAX_DEPTH} levels")],
            source,
        ) from None
    except ValueError as e:  # anything else the decoder refuses
        raise ScenarioError([Problem("", f"invalid JSON: {e}")], source) from None
    problems = document_problems(data)
    if problems:
        raise ScenarioError(problems, source)
    return data


def document_problems(data: Any) -> list[Problem]:
    """Problems of a parsed JSON value as a document (not yet as a scenario), found without recursion."""
    problems: list[Problem] = []
    stack: list[tuple[Any, tuple[object, ...]]] = [(data, ())]
    while stack and len(problems) < 100:
        value, loc = stack.pop()
        if len(loc) > MAX_DEPTH:
            problems.append(Problem(json_path(loc[:MAX_DEPTH]), f"nested deeper than {MAX_DEPTH} levels"))
            continue
        if isinstance(value, dict):
            for k, v in value.items():
                if not isinstance(k, str) or not _valid_text(k):
                    problems.append(Problem(json_path(loc), f"key {k!r} is not valid Unicode text"))
                    continue
                stack.append((v, (*loc, k)))
        elif isinstance(value, list | tuple):
            stack.extend((v, (*loc, i)) for i, v in enumerate(value))
        elif isinstance(value, str):
            if not _valid_text(value):
                problems.append(
                    Problem(json_path(loc), f"{value[:40]!r} is not valid Unicode text (a lone surrogate)")
                )
        elif isinstance(value, float) and not math.isfinite(value):
            problems.append(
                Problem(json_path(loc), f"{value} is not a finite number (NaN, Infinity or an overflow)")
            )
        elif isinstance(value, _BigNumber):
            problems.append(
                Problem(
                    json_path(loc),
                    f"an integer of {value.digits} digits; numbers have at most {MAX_NUMBER_DIGITS} digits",
                )
            )
    return sorted(problems, key=lambda q: q.path)


def _valid_text(s: str) -> bool:
    try:
        s.encode("utf-8")
    except UnicodeEncodeError:
        return False
    return True


def from_dict(
    data: Any, source: str | None = None, _document_checked: bool = False
) -> tuple[Scenario, list[Problem]]:
    """Validate a parsed scenario (a dict), resolve defaults, run the cross-field checks.

    Raises :class:`ScenarioError` listing every problem; no other exception leaves for any input.
    """
    _load_plugins()
    if not isinstance(data, dict):
        raise ScenarioError([Problem("", 'a scenario is a JSON object: {"players": [...], ...}')], source)
    problems = [] if _document_checked else document_problems(data)
    if problems:
        raise ScenarioError(problems, source)
    try:
        scn = Scenario.model_validate(data)
    except ValidationError as e:
        raise ScenarioError([_problem(err) for err in e.errors()], source) from None  # pyright: ignore[reportArgumentType]
    try:
        scn = resolve(scn)
    except ScenarioError as e:
        raise ScenarioError(e.problems, source) from None
    errors, warnings = check(scn)
    if errors:
        raise ScenarioError(errors, source)
    return scn, warnings


def _load_plugins() -> None:
    """Import the behaviour registry so that every built-in script name and parameter model is known.

    Imported at run time (not at module level) so that this lower layer does not depend on behaviours.
    """
    importlib.import_module("skyemu.behaviors")
    importlib.import_module("skyemu.control.timestep_check")  # timestep vs airframe rule (issue 10)


def resolve(scn: Scenario) -> Scenario:
    """Fill in the world (a default small town when absent) and the spawn section (one per group)."""
    world = scn.world if scn.world is not None else default_world(scn)
    spawn = scn.spawn
    if spawn is None:
        hubs = [p.name for p in world.pads if p.kind == "hub"]
        spawn = []
        for i, player in enumerate(scn.players):
            if i < len(hubs):
                spawn.append(SpawnGroup(group=player.group, pads=[hubs[i]], count=1))
            else:
                raise ScenarioError(
                    [
                        Problem(
                            f"players[{i}]",
                            f"group '{player.group}' has no start pad: the world has {len(hubs)} hub pad(s) "
                            f"for {len(scn.players)} groups; add hub pads or a 'spawn' section",
                        )
                    ]
                )
    return scn.model_copy(update={"world": world, "spawn": spawn})


def default_world(scn: Scenario) -> World:
    """The small town used when a file (e.g. the original format) has no ``world``: 200 × 200 m.

    One blue hub pad per player group along the south edge, two orange pickup and two red customer pads,
    a few buildings and trees.
    """
    pads = [
        Pad(name=f"hub{i + 1}", kind="hub", pos=(30.0 + 12.0 * i, 20.0, 0.0)) for i in range(len(scn.players))
    ]
    pads += [
        Pad(name="pickup1", kind="pickup", pos=(160.0, 40.0, 0.0)),
        Pad(name="pickup2", kind="pickup", pos=(40.0, 160.0, 0.0)),
        Pad(name="customer1", kind="customer", pos=(170.0, 170.0, 0.0)),
        Pad(name="customer2", kind="customer", pos=(100.0, 100.0, 12.0)),
    ]
    buildings = [
        Building(name="tower", center=(100.0, 100.0), size=(16.0, 16.0, 12.0)),
        Building(name="north_block", center=(90.0, 150.0), size=(30.0, 14.0, 18.0)),
        Building(name="east_block", center=(150.0, 95.0), size=(14.0, 30.0, 25.0)),
        Building(name="west_block", center=(45.0, 90.0), size=(20.0, 20.0, 8.0)),
    ]
    trees = [Tree(pos=(x, y)) for x, y in ((70.0, 60.0), (125.0, 60.0), (130.0, 130.0), (60.0, 125.0))]
    return World(size=(200.0, 200.0), pads=pads, buildings=buildings, trees=trees)


def _problem(err: dict[str, Any]) -> Problem:
    loc = tuple(
        part
        for k, part in enumerate(err["loc"])
        # drop the union tag pydantic inserts after players[i]
        if not (
            isinstance(part, str) and part in PLAYER_TAGS and k > 0 and isinstance(err["loc"][k - 1], int)
        )
    )
    msg = err["msg"]
    if err["type"] == "extra_forbidden":
        msg = "unknown key"
    elif err["type"] == "missing":
        msg = "required key is missing"
    elif err["type"] == "union_tag_invalid":
        loc = (*loc, "type")
        msg = f"unknown type {err['ctx'].get('tag')}; expected 'Drone' or 'Car'"
    elif "input" in err and not isinstance(err["input"], dict | list) and "(got " not in msg:
        msg = f"{msg} (got {_short(err['input'])})"
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    return Problem(json_path(loc), msg)


def _short(x: object) -> str:
    """``repr`` of a bad input, cut to a readable length."""
    r = repr(x)
    return r if len(r) <= 60 else r[:57] + "…"
