"""Scenario overrides: ``KEY=VALUE`` where KEY is a path into the scenario data.

Path syntax (documented in ``docs/campaigns.md``)::

    logistics.policy                          an object key
    players[0].playerFeatures.unladenWeight   a list element by index (``[-1]`` counts from the end)
    players[*].playerFeatures.maxThrust       every element of a list
    world.baseStations[0].mastHeight
    network.baseStations["BaseStation"].txPower   a key written in quotes (any characters)

VALUE is parsed as JSON (``15``, ``2.5``, ``true``, ``null``, ``"x"``, ``[1, 2]``, ``{"a": 1}``) and falls
back to the plain string when it is not JSON (``logistics.policy=nearest``). Overrides are applied to the
file's data before validation, in order; missing objects on the way are created (so a default that the file
omits can be set), lists are never extended. The result is validated exactly like a file, and every problem
that concerns an overridden value names the override.
"""

from __future__ import annotations

import copy
import difflib
import json
import re
import warnings
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from skyemu.scenario import Problem, Scenario, ScenarioError, from_dict, load_with_warnings

if TYPE_CHECKING:
    from skyemu.scenario.source import SkyemuWarning

Segment = str | int  #: an object key, a list index, or the wildcard ``"*"`` (stored as the str ``"[*]"``)
WILDCARD = "[*]"

_TOKEN = re.compile(
    r"""
    (?P<key>[A-Za-z_][A-Za-z0-9_\-]*)        # bare key
  | \[(?P<index>-?\d+)\]                     # [3], [-1]
  | \[(?P<star>\*)\]                         # [*]
  | \[\s*"(?P<quoted>(?:[^"\\]|\\.)*)"\s*\]  # ["any key"]
  | (?P<dot>\.)
    """,
    re.VERBOSE,
)


class OverrideError(ScenarioError):
    """An override that cannot be parsed or applied (bad syntax, a path that does not exist)."""


def parse_path(key: str) -> list[Segment]:
    """Parse an override path into segments: ``"players[0].x"`` → ``["players", 0, "x"]``.

    Raises:
        OverrideError: the path is empty or malformed (the message shows where).
    """
    segs: list[Segment] = []
    pos = 0
    need_key = True  # at the start or after a dot: a key must follow
    s = key.strip()
    if not s:
        raise OverrideError(
            [Problem("", "empty override path; write KEY=VALUE, e.g. logistics.policy=nearest")]
        )
    while pos < len(s):
        m = _TOKEN.match(s, pos)
        if m is None or (m.group("dot") and need_key) or (m.group("key") and not need_key):
            raise OverrideError([Problem(key, f"bad override path at character {pos + 1}: {s[pos:]!r}")])
        if m.group("key") is not None:
            segs.append(m.group("key"))
            need_key = False
        elif m.group("index") is not None:
            if need_key and not segs:
                raise OverrideError([Problem(key, "an override path starts with a key, e.g. players[0]")])
            segs.append(int(m.group("index")))
            need_key = False
        elif m.group("star") is not None:
            if not segs:
                raise OverrideError([Problem(key, "an override path starts with a key, e.g. players[*]")])
            segs.append(WILDCARD)
            need_key = False
        elif m.group("quoted") is not None:
            segs.append(json.loads(f'"{m.group("quoted")}"'))
            need_key = False
        else:  # dot
            need_key = True
        pos = m.end()
    if need_key:
        raise OverrideError([Problem(key, "an override path ends with a key, not with '.'")])
    return segs


def format_path(segs: Iterable[Segment]) -> str:
    """Render segments as a path (the inverse of :func:`parse_path`)."""
    out = ""
    for s in segs:
        if isinstance(s, int):
            out += f"[{s}]"
        elif s == WILDCARD:
            out += "[*]"
        elif re.fullmatch(r"[A-Za-z_][A-Za-z0-9_\-]*", s):
            out += f".{s}" if out else s
        else:
            out += f"[{json.dumps(s)}]"
    return out


def parse_value(text: str) -> Any:
    """JSON value of ``text``; the plain string when it is not JSON."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def parse_assignment(text: str) -> tuple[str, Any]:
    """``"KEY=VALUE"`` → ``(KEY, VALUE)``: the path checked, the value parsed by :func:`parse_value`.

    Raises:
        OverrideError: no ``=`` or a malformed path.
    """
    key, eq, value = text.partition("=")
    if not eq:
        raise OverrideError([Problem("", f"override {text!r} has no '='; write KEY=VALUE, e.g. seed=3")])
    parse_path(key)
    return key.strip(), parse_value(value.strip())


def _apply_one(data: Any, segs: list[Segment], value: Any, key: str) -> None:
    """Set ``value`` at ``segs`` in ``data`` (in place)."""

    def walk(node: Any, i: int, where: list[Segment]) -> None:
        seg = segs[i]
        last = i == len(segs) - 1
        here = format_path(where) or "the scenario"
        if isinstance(seg, int) or seg == WILDCARD:
            if not isinstance(node, list):
                kind = "missing" if node is None else f"an object, not a list (keys: {_keys(node)})"
                raise OverrideError([Problem(key, f"{here} is {kind}; cannot index it with [{_idx(seg)}]")])
            if seg == WILDCARD:
                targets = range(len(node))
            else:
                if not -len(node) <= seg < len(node):
                    raise OverrideError(
                        [Problem(key, f"{here} has {len(node)} entries; index {seg} is out of range")]
                    )
                targets = [seg % len(node)]
            for j in targets:
                if last:
                    node[j] = copy.deepcopy(value)
                else:
                    nxt = segs[i + 1]
                    if node[j] is None and isinstance(nxt, str) and nxt != WILDCARD:
                        node[j] = {}  # a null element becomes the object the path goes into
                    walk(node[j], i + 1, [*where, j])
            return
        if not isinstance(node, dict):
            if isinstance(node, list):
                fix = format_path([*where, 0, seg])
                msg = (
                    f"{here} is a list of {len(node)} entries, so it has no key {seg!r}; index it, e.g. {fix}"
                )
            else:
                msg = f"{here} is {node!r}, not an object, so it has no key {seg!r}"
            raise OverrideError([Problem(key, msg)])
        if last:
            node[seg] = copy.deepcopy(value)
            return
        nxt = segs[i + 1]
        if node.get(seg) is None:
            if isinstance(nxt, int) or nxt == WILDCARD:
                raise OverrideError(
                    [
                        Problem(
                            key, f"{format_path([*where, seg])} is not in the scenario file; no list to index"
                        )
                    ]
                )
            node[seg] = {}
        walk(node[seg], i + 1, [*where, seg])

    walk(data, 0, [])


def _idx(seg: Segment) -> str:
    return "*" if seg == WILDCARD else str(seg)


def _keys(node: Any) -> str:
    return ", ".join(map(str, list(node)[:12])) if isinstance(node, dict) else "-"


def apply_overrides(data: Mapping[str, Any], overrides: Mapping[str, Any] | None) -> dict[str, Any]:
    """A deep copy of scenario ``data`` (a parsed file) with ``overrides`` (path → value) applied in order.

    Raises:
        OverrideError: a malformed path or one that cannot exist in ``data`` (a list index out of range, a
            key into a list, an index into an object); each problem names the override.
    """
    out = copy.deepcopy(dict(data))
    problems: list[Problem] = []
    for key, value in (overrides or {}).items():
        try:
            _apply_one(out, parse_path(key), value, key)
        except OverrideError as e:
            problems += [Problem(f"--set {key}", p.message) for p in e.problems]
    if problems:
        raise OverrideError(problems)
    return out


def _matches(problem_path: str, key: str) -> bool:
    """Does a validation problem at ``problem_path`` concern the override at ``key``? (At, below or above
    the overridden value; ``[*]`` matches any index.)"""
    try:
        segs = parse_path(key)
        where = parse_path(problem_path) if problem_path else []
    except OverrideError:
        return False
    n = min(len(segs), len(where))
    if n == 0:
        return False
    return all(
        a == b or (a == WILDCARD and isinstance(b, int)) for a, b in zip(segs[:n], where[:n], strict=True)
    )


def _suggest(base: dict[str, Any] | None, problem_path: str) -> str:
    """``; did you mean 'x'?`` for an unknown key, from the keys of the resolved base scenario."""
    if base is None:
        return ""
    try:
        segs = parse_path(problem_path)
    except OverrideError:
        return ""
    node: Any = base
    for s in segs[:-1]:
        try:
            node = node[s]
        except (KeyError, IndexError, TypeError):
            return ""
    if not isinstance(node, dict) or not isinstance(segs[-1], str):
        return ""
    close = difflib.get_close_matches(segs[-1], [str(k) for k in node], n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


def annotate(
    error: ScenarioError, overrides: Mapping[str, Any], base: dict[str, Any] | None
) -> ScenarioError:
    """``error`` with every problem that concerns an override naming it (``from --set KEY=VALUE``)."""
    problems = []
    for p in error.problems:
        keys = [k for k in overrides if _matches(p.path, k)]
        if not keys:
            problems.append(p)
            continue
        hint = _suggest(base, p.path) if p.message == "unknown key" else ""
        sets = ", ".join(f"--set {k}={json.dumps(overrides[k])}" for k in keys)
        problems.append(Problem(p.path, f"{p.message}{hint} (from {sets})"))
    return OverrideError(problems, error.source)


def read_data(path: str | Path) -> dict[str, Any]:
    """The parsed JSON object of a scenario file (its ``name`` defaulting to the file's stem).

    Raises:
        ScenarioError: the file is missing, not JSON or not an object (the loader's own messages).
    """
    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        load_with_warnings(p)  # raises the loader's message for this file
        raise
    if not isinstance(data, dict):
        load_with_warnings(p)
        raise ScenarioError([Problem("", "a scenario is a JSON object")], str(p))
    data.setdefault("name", p.stem)
    return data


def from_data(
    data: Mapping[str, Any], overrides: Mapping[str, Any] | None = None, source: str | None = None
) -> tuple[Scenario, list[Problem]]:
    """Validate scenario ``data`` with ``overrides`` applied; problems from overridden values name them."""
    if not overrides:
        return from_dict(dict(data), source=source)
    changed = apply_overrides(data, overrides)
    try:
        return from_dict(changed, source=source)
    except ScenarioError as e:
        try:
            base = from_dict(dict(data), source=source)[0].model_dump(mode="json")
        except ScenarioError:
            base = None
        raise annotate(e, overrides, base) from None


def source_data(source: Any) -> dict[str, Any]:
    """The raw data of a scenario source: a file's parsed JSON, a copy of a dict, a Scenario's set fields."""
    if isinstance(source, str | Path):
        return read_data(source)
    if isinstance(source, Mapping):
        return copy.deepcopy(dict(source))
    if isinstance(source, Scenario):
        return source.model_dump(mode="json", exclude_unset=True)
    raise ScenarioError(
        [Problem("", f"a scenario is a file path, a dict or a Scenario, not {type(source).__name__}")]
    )


def scenario_warnings_with_overrides(
    source: Any, overrides: Mapping[str, Any] | None = None
) -> tuple[Scenario, list[tuple[type[SkyemuWarning], Problem]]]:
    """:func:`skyemu.scenario.source.scenario_warnings` of ``source`` with ``overrides`` applied first.

    Raises:
        ScenarioError: the source or an override is invalid; problems from overrides name them.
    """
    from skyemu.scenario.source import scenario_warnings

    if not overrides:
        return scenario_warnings(source)
    data = source_data(source)
    where = str(source) if isinstance(source, str | Path) else None
    changed = apply_overrides(data, overrides)
    try:
        return scenario_warnings(changed)
    except ScenarioError as e:
        try:
            base = from_dict(copy.deepcopy(data))[0].model_dump(mode="json")
        except ScenarioError:
            base = None
        e.source = e.source or where
        raise annotate(e, overrides, base) from None


def load(source: Any, overrides: Mapping[str, Any] | None = None, *, warn: bool = True) -> Scenario:
    """A ready-to-run scenario from a path, a dict or a Scenario with ``overrides`` (path → value) applied.

    Example::

        scn = load("scenarios/third.json", {"world.baseStations[0].mastHeight": 30, "seed": 4})

    With ``warn``, the scenario's warnings are issued through :mod:`warnings` (as :func:`skyemu.load`).

    Raises:
        ScenarioError: the source or an override is invalid; problems from overrides name them.
    """
    scn, found = scenario_warnings_with_overrides(source, overrides)
    if warn:
        for category, problem in found:
            warnings.warn(str(problem), category, stacklevel=3)
    return scn
