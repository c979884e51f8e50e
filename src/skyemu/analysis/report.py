"""Campaign reports from a sweep's ``results.parquet``: a metric against a parameter, mean and 95 % CI.

For each metric ``y``: the ``ok`` runs are grouped by (``hue``, ``x``); each group's mean over its runs
(the seeds) and the two-sided 95 % Student-t confidence interval of that mean,
``mean ± t(0.975, n − 1) · s / √n`` (s: sample standard deviation; no interval for n = 1). Runs whose
metric is missing (e.g. no delivery, so no mean delivery time) are left out of their group and counted in
``n_missing``. Outputs, in ``DIR/report/`` by default:

- ``<y>__vs__<x>[__by__<hue>].png`` and ``.pdf``: one line per hue value with its CI band (error bars);
- the same stem ``.csv`` and ``.md``: the table the figure draws (hue, x, n, mean, CI, std, n_missing);
- ``report.md``: every table and figure.
"""

from __future__ import annotations

import csv
import json
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq

#: metrics drawn when none is asked for (those present in the table)
DEFAULT_METRICS = (
    "logistics.delivery_time_s.mean",
    "network.pdr",
    "logistics.energy_per_delivered_kg_wh",
)
TABLE_COLUMNS = ("hue", "x", "n", "mean", "ci95_low", "ci95_high", "std", "n_missing")


class ReportError(ValueError):
    """A report that cannot be made as asked (no results, unknown column); the message says how to fix it."""


@dataclass(frozen=True)
class Group:
    """Statistics of one (hue, x) group over its runs.

    Attributes:
        hue, x: the group's values (hue None without a hue parameter).
        n: runs with a value; n_missing: ok runs without one.
        mean, std: of the metric (std: sample, ddof 1; NaN for n < 2).
        ci95_low, ci95_high: 95 % confidence interval of the mean (NaN for n < 2).
    """

    hue: Any
    x: Any
    n: int
    mean: float
    ci95_low: float
    ci95_high: float
    std: float
    n_missing: int


def ci95(values: Sequence[float]) -> tuple[float, float, float, float]:
    """``(mean, low, high, std)`` of ``values``: the mean with its two-sided 95 % Student-t interval."""
    from scipy import stats

    a = np.asarray(values, dtype=float)
    n = a.size
    if n == 0:
        return (math.nan, math.nan, math.nan, math.nan)
    mean = float(a.mean())
    if n < 2:
        return mean, math.nan, math.nan, math.nan
    std = float(a.std(ddof=1))
    half = float(stats.t.ppf(0.975, n - 1)) * std / math.sqrt(n)
    return mean, mean - half, mean + half, std


def load_results(sweep_dir: str | Path) -> tuple[list[dict[str, Any]], list[str]]:
    """Rows of ``sweep_dir/results.parquet`` and the sweep's parameter columns (from ``sweep.json``)."""
    d = Path(sweep_dir)
    path = d / "results.parquet"
    if not path.is_file():
        raise ReportError(f"{d} has no results.parquet; run skyemu sweep ... --out {d} first")
    rows = pq.read_table(path).to_pylist()
    params: list[str] = []
    if (d / "sweep.json").is_file():
        params = list(json.loads((d / "sweep.json").read_text())["definition"]["parameters"])
    return rows, params


def _sort_key(v: Any) -> tuple[int, Any]:
    return (0, v) if isinstance(v, int | float) and not isinstance(v, bool) else (1, str(v))


def summarize(rows: list[dict[str, Any]], y: str, x: str, hue: str | None = None) -> list[Group]:
    """Group the ``ok`` rows by (hue, x) and compute each group's mean and 95 % CI of ``y``."""
    cols = set().union(*(r.keys() for r in rows)) if rows else set()
    for name, what in ((y, "--y"), (x, "--x"), (hue, "--hue")):
        if name is not None and name not in cols:
            raise ReportError(f"{what} {name!r} is not a column of results.parquet; see skyemu report --list")
    groups: dict[tuple[Any, Any], list[float]] = {}
    missing: dict[tuple[Any, Any], int] = {}
    for r in rows:
        if r.get("status") != "ok":
            continue
        key = (r.get(hue) if hue else None, r.get(x))
        v = r.get(y)
        groups.setdefault(key, [])
        if v is None or (isinstance(v, float) and not math.isfinite(v)):
            missing[key] = missing.get(key, 0) + 1
        else:
            groups[key].append(float(v))
    if not groups:
        raise ReportError("results.parquet has no successful runs to report")
    out = []
    for (h, xv), vals in sorted(groups.items(), key=lambda kv: (_sort_key(kv[0][0]), _sort_key(kv[0][1]))):
        mean, lo, hi, std = ci95(vals)
        out.append(Group(h, xv, len(vals), mean, lo, hi, std, missing.get((h, xv), 0)))
    return out


def _stem(y: str, x: str, hue: str | None) -> str:
    safe = lambda s: re.sub(r"[^A-Za-z0-9.+\-]+", "-", s.replace("[", "").replace("]", "")).strip("-")  # noqa: E731
    return f"{safe(y)}__vs__{safe(x)}" + (f"__by__{safe(hue)}" if hue else "")


def draw(groups: list[Group], y: str, x: str, hue: str | None = None):
    """A matplotlib figure: ``y`` against ``x``, one line per hue value, 95 % CI error bars and band.

    Returns:
        (figure, {hue: (x positions, means)}) — the plotted data, per line.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 4.5), layout="constrained")
    xs_all = sorted({g.x for g in groups}, key=_sort_key)
    numeric = all(isinstance(v, int | float) and not isinstance(v, bool) for v in xs_all)
    pos = {v: (float(v) if numeric else float(i)) for i, v in enumerate(xs_all)}
    lines: dict[Any, tuple[np.ndarray, np.ndarray]] = {}
    for h in sorted({g.hue for g in groups}, key=_sort_key):
        gs = [g for g in groups if g.hue == h and g.n > 0]
        if not gs:
            continue
        px = np.array([pos[g.x] for g in gs])
        m = np.array([g.mean for g in gs])
        lo = np.array([g.ci95_low for g in gs])
        hi = np.array([g.ci95_high for g in gs])
        label = f"{hue} = {h}" if hue else None
        err = np.vstack([m - lo, hi - m])
        ax.errorbar(px, m, yerr=np.where(np.isfinite(err), err, 0.0), marker="o", capsize=4, label=label)
        if np.isfinite(lo).all() and len(px) > 1:
            ax.fill_between(px, lo, hi, alpha=0.15)
        lines[h] = (px, m)
    if not numeric:
        ax.set_xticks([pos[v] for v in xs_all], [str(v) for v in xs_all])
    ns = sorted({g.n for g in groups})
    n_text = f"n = {ns[0]}" if len(ns) == 1 else f"n = {ns[0]}–{ns[-1]}"
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_title(f"{y}: mean and 95 % CI over seeds ({n_text} per point)", fontsize=10)
    ax.grid(True, alpha=0.3)
    if hue:
        ax.legend(fontsize=8)
    return fig, lines


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "" if not math.isfinite(v) else f"{v:.6g}"
    return "" if v is None else str(v)


def write_table(groups: list[Group], path_csv: Path, path_md: Path, y: str, x: str, hue: str | None) -> None:
    """The groups as CSV (full precision) and as a Markdown table (6 significant digits)."""
    with open(path_csv, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow([hue or "hue", x, "n", f"mean({y})", "ci95_low", "ci95_high", "std", "n_missing"])
        for g in groups:
            w.writerow([g.hue, g.x, g.n, g.mean, g.ci95_low, g.ci95_high, g.std, g.n_missing])
    head = [hue or "", x, "n", f"mean {y}", "95 % CI", "std", "missing"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for g in groups:
        ci = f"[{_fmt(g.ci95_low)}, {_fmt(g.ci95_high)}]" if math.isfinite(g.ci95_low) else ""
        cells = [_fmt(g.hue), _fmt(g.x), str(g.n), _fmt(g.mean), ci, _fmt(g.std), str(g.n_missing)]
        lines.append("| " + " | ".join(cells) + " |")
    path_md.write_text("\n".join(lines) + "\n")


def report(
    sweep_dir: str | Path,
    y: Sequence[str] | None = None,
    x: str | None = None,
    hue: str | None = None,
    out_dir: str | Path | None = None,
) -> list[Path]:
    """Figures (PNG, PDF) and tables (CSV, Markdown) for each metric in ``y``; returns the files written.

    ``x`` defaults to the sweep's first parameter, ``hue`` to its second (if any, and not ``x``); ``y`` to
    the :data:`DEFAULT_METRICS` present in the table.
    """
    rows, params = load_results(sweep_dir)
    if x is None:
        if not params:
            raise ReportError("the sweep has no parameters; give --x COLUMN (e.g. seed)")
        x = params[0]
    if hue is None:
        others = [p for p in params if p != x]
        hue = others[0] if others else None
    cols = set().union(*(r.keys() for r in rows)) if rows else set()
    metrics = list(y) if y else [m for m in DEFAULT_METRICS if m in cols]
    if not metrics:
        raise ReportError("give the metric(s) with --y COLUMN; skyemu report DIR --list shows the columns")
    out = Path(out_dir) if out_dir is not None else Path(sweep_dir) / "report"
    out.mkdir(parents=True, exist_ok=True)
    files: list[Path] = []
    md = [f"# Sweep report: {Path(sweep_dir).name}", ""]
    import matplotlib.pyplot as plt

    for metric in metrics:
        groups = summarize(rows, metric, x, hue)
        if not any(g.n for g in groups):
            if y:
                raise ReportError(
                    f"no successful run has a value of {metric!r} (e.g. no delivery in any run)"
                )
            md += [f"## {metric}", "", "No run has a value (e.g. no delivery in any run); not drawn.", ""]
            continue
        stem = _stem(metric, x, hue)
        fig, _ = draw(groups, metric, x, hue)
        for ext in ("png", "pdf"):
            p = out / f"{stem}.{ext}"
            fig.savefig(p, dpi=150)
            files.append(p)
        plt.close(fig)
        write_table(groups, out / f"{stem}.csv", out / f"{stem}.md", metric, x, hue)
        files += [out / f"{stem}.csv", out / f"{stem}.md"]
        md += [f"## {metric} vs {x}" + (f" by {hue}" if hue else ""), "", f"![{metric}]({stem}.png)", ""]
        md += [(out / f"{stem}.md").read_text(), ""]
    (out / "report.md").write_text("\n".join(md))
    files.append(out / "report.md")
    return files


def columns(sweep_dir: str | Path) -> tuple[list[str], list[str]]:
    """(parameter columns, numeric metric columns) of a sweep's results."""
    rows, params = load_results(sweep_dir)
    cols: dict[str, None] = {}
    for r in rows:
        for k, v in r.items():
            if isinstance(v, int | float) and not isinstance(v, bool):
                cols.setdefault(k, None)
    skip = {*params, "seed", "wall_time_s", "realtime_factor"}
    return params, [c for c in cols if c not in skip]
