"""Scenario errors: every problem found in a file, each with its JSON path."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Problem:
    """One problem in a scenario file.

    Attributes:
        path: JSON path of the offending value, e.g. ``players[0].playerFeatures.maxThrust``.
        message: what is wrong and, where possible, how to fix it.
    """

    path: str
    message: str

    def __str__(self) -> str:
        return f"{self.path}: {self.message}" if self.path else self.message


class ScenarioError(ValueError):
    """A scenario file that cannot be used; lists every problem found.

    The CLI prints :attr:`problems` one per line and exits with status 2.
    """

    def __init__(self, problems: list[Problem], source: str | None = None) -> None:
        self.problems = list(problems)
        self.source = source
        head = f"{source}: " if source else ""
        lines = "\n".join(f"  {p}" for p in self.problems)
        super().__init__(f"{head}{len(self.problems)} problem(s) in scenario\n{lines}")


def json_path(loc: tuple[object, ...]) -> str:
    """Render a pydantic error location as a JSON path (``a.b[0].c``)."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out
