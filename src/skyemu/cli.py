"""The ``skyemu`` command line (typer).

Every user error (bad scenario, bad option) prints one clear message and exits with status 2; no
traceback reaches the user for a bad input. Help is plain text (``-h`` or ``--help``), shell completion is
typer's (``--install-completion``), and ``--json`` makes ``validate`` and ``run`` print JSON on stdout.
"""

from __future__ import annotations

import enum
import errno
import json
import math
import sys
from pathlib import Path
from typing import Annotated, Any, NoReturn

import typer
from rich.markup import escape
from rich.table import Table

from skyemu.console import RunProgress, err, out, status
from skyemu.scenario import Problem, ScenarioError
from skyemu.scenario.errors import aggregate
from skyemu.sim.errors import SetupError
from skyemu.sim.signals import Interrupts

HELP = {"help_option_names": ["-h", "--help"]}
app = typer.Typer(
    no_args_is_help=True, rich_markup_mode=None, context_settings=HELP,
    help="skyemu: drone fleets + wireless network.",
)  # fmt: skip
net_app = typer.Typer(
    no_args_is_help=True, rich_markup_mode=None, context_settings=HELP,
    help="Network tools: link budget, node exec, cleanup.",
)  # fmt: skip
app.add_typer(net_app, name="net")


class NetworkMode(enum.StrEnum):
    """``--network`` choices."""

    off = "off"
    sim = "sim"
    emu = "emu"


class PropagationModel(enum.StrEnum):
    """``net link --model`` choices (Mininet-WiFi's spelling, plus airToGround)."""

    friis = "friis"
    logDistance = "logDistance"
    logNormalShadowing = "logNormalShadowing"
    ITU = "ITU"
    twoRayGround = "twoRayGround"
    airToGround = "airToGround"


class Compat(enum.StrEnum):
    """``--compat`` choices."""

    mininet_wifi = "mininet-wifi"


def _version(value: bool) -> None:
    if value:
        from skyemu.provenance import git_state, version

        commit = git_state()["git_commit"]
        out.print(f"skyemu {version()}" + (f" (git {commit[:12]})" if commit else ""), highlight=False)
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="print the version and exit")
    ] = False,
) -> None:
    """skyemu: drone fleets + wireless network."""


def fail(message: str, code: int = 2) -> NoReturn:
    """Print ``message`` on stderr (as text: user strings may hold rich markup) and exit with ``code``."""
    err.print(f"[bold red]error:[/] {escape(message)}", highlight=False)
    raise typer.Exit(code)


def _load(path: Path, as_json: bool = False) -> tuple[Any, list[Problem]]:
    """The resolved scenario and its warnings (each once); exit 2 listing every problem."""
    from skyemu.scenario.source import scenario_warnings

    try:
        scn, found = scenario_warnings(path)
    except ScenarioError as e:
        if as_json:
            print(json.dumps({"ok": False, "file": str(path), "problems": [_problem(p) for p in e.problems]}))
        err.print(f"[bold red]{escape(str(path))}: {len(e.problems)} problem(s)[/]", highlight=False)
        for line in aggregate(e.problems):
            err.print(f"  {line}", highlight=False, markup=False)
        raise typer.Exit(2) from None
    return scn, list({str(w): w for _, w in found}.values())


SET_HELP = (
    "override a scenario value: KEY=VALUE, KEY a path such as players[0].playerFeatures.unladenWeight or "
    "world.baseStations[0].mastHeight, VALUE JSON or a plain string (repeatable; see docs/campaigns.md)"
)


def _overrides(sets: list[str] | None) -> dict:
    """``--set KEY=VALUE`` options → ``{path: value}`` (exit 2 naming a malformed one)."""
    from skyemu.campaigns.overrides import parse_assignment

    result: dict = {}
    for text in sets or []:
        try:
            key, value = parse_assignment(text)
        except ScenarioError as e:
            fail(f"--set {text}: {e.problems[0]}")
        result[key] = value
    return result


def _load_set(path: Path, overrides: dict, as_json: bool = False) -> tuple[Any, list[Problem]]:
    """:func:`_load` with overrides applied before validation (their problems name the ``--set``)."""
    if not overrides:
        return _load(path, as_json)
    from skyemu.campaigns.overrides import scenario_warnings_with_overrides

    try:
        scn, found = scenario_warnings_with_overrides(path, overrides)
    except ScenarioError as e:
        if as_json:
            print(json.dumps({"ok": False, "file": str(path), "problems": [_problem(p) for p in e.problems]}))
        err.print(f"[bold red]{path} with --set: {len(e.problems)} problem(s)[/]", highlight=False)
        for p in e.problems:
            err.print(f"  {p}", highlight=False, markup=False)
        raise typer.Exit(2) from None
    return scn, list({str(w): w for _, w in found}.values())


def _problem(p: Problem) -> dict[str, str]:
    return {"path": p.path, "message": p.message}


def _print_warnings(warnings: list[Problem], quiet: bool = False) -> None:
    """Each warning once on stderr, as text (none with ``--no-warnings``); a warning repeated at many paths is
    one line with a count."""
    if quiet:
        return
    for line in aggregate(warnings):
        err.print(f"[yellow]warning:[/] {escape(line)}", highlight=False)


NoWarnings = Annotated[
    bool,
    typer.Option("--no-warnings", help="print no warnings (or acknowledge them in the scenario)"),
]


@app.command()
def validate(
    scenario: Annotated[Path, typer.Argument(help="scenario JSON file", metavar="SCENARIO")],
    as_json: Annotated[
        bool, typer.Option("--json", help='print {"ok", "file", "scenario", "warnings", "problems"} as JSON')
    ] = False,
    no_warnings: NoWarnings = False,
    set_: Annotated[list[str] | None, typer.Option("--set", help=SET_HELP)] = None,
) -> None:
    """Check a scenario file: print ok (exit 0) or every problem with its JSON path (exit 2)."""
    scn, warnings = _load_set(scenario, _overrides(set_), as_json)
    _print_warnings(warnings, no_warnings or as_json)
    if as_json:
        doc = {"ok": True, "file": str(scenario), "scenario": scn.name,
               "warnings": [_problem(w) for w in warnings], "problems": []}  # fmt: skip
        print(json.dumps(doc))
        return
    out.print("ok")


@app.command()
def run(
    scenario: Annotated[Path, typer.Argument(help="scenario JSON file", metavar="SCENARIO")],
    out_dir: Annotated[
        Path | None, typer.Option("--out", help="run folder (default runs/<name>-<UTC time>); new or empty")
    ] = None,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="replace an old run folder given with --out")
    ] = False,
    duration: Annotated[float | None, typer.Option(help="simulated seconds (overrides the scenario)")] = None,
    seed: Annotated[int | None, typer.Option(help="random seed (overrides the scenario)")] = None,
    realtime: Annotated[bool, typer.Option("--realtime", help="pace to the wall clock")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="no progress, status lines or table")] = False,
    as_json: Annotated[
        bool, typer.Option("--json", help="print the summary (summary.json plus run_dir) as JSON on stdout")
    ] = False,
    no_warnings: NoWarnings = False,
    plots: Annotated[bool, typer.Option("--plots/--no-plots", help="draw plots/ at the end")] = True,
    plot_format: Annotated[
        str, typer.Option("--plot-format", help="comma-separated plot formats: png, pdf, svg")
    ] = "png",
    network: Annotated[
        NetworkMode | None, typer.Option(help="network mode (overrides the scenario's network.mode)")
    ] = None,
    allow_apps: Annotated[
        bool,
        typer.Option(
            "--allow-apps",
            help="emulated mode: start the programs the scenario lists in network.emulation.apps "
            "(as user nobody unless an app sets user); also implied by --network emu",
        ),
    ] = False,
    pcap: Annotated[
        bool, typer.Option("--pcap/--no-pcap", help="simulated network: write network.pcap (radiotap)")
    ] = True,
    viewer: Annotated[bool, typer.Option("--viewer", help="serve a live 3-D view in the browser")] = False,
    host: Annotated[
        str, typer.Option(help="viewer address (127.0.0.1 unless you need it elsewhere)")
    ] = "127.0.0.1",
    port: Annotated[int, typer.Option(help="viewer port")] = 8080,
    mavlink: Annotated[
        bool,
        typer.Option("--mavlink", help="a PX4-compatible MAVLink endpoint per drone (implies --realtime)"),
    ] = False,
    speed: Annotated[float, typer.Option(help="real-time factor with --realtime / --mavlink")] = 1.0,
    set_: Annotated[list[str] | None, typer.Option("--set", help=SET_HELP)] = None,
) -> None:
    """Run a scenario (headless unless --viewer) and write its run folder.

    Progress goes to stderr: a bar on a terminal, a plain line every few seconds otherwise (logs, CI, batch
    jobs). The summary table and "results: DIR" go to stdout, or with --json the summary as JSON.
    """
    from skyemu.scenario.limits import SEED_MAX, TIME_S

    if duration is not None and not (math.isfinite(duration) and 0 < duration <= TIME_S):
        fail(f"--duration must be a number of seconds > 0 and ≤ {TIME_S:g} (got {duration})")
    if seed is not None and not 0 <= seed <= SEED_MAX:
        fail(f"--seed must be an integer from 0 to {SEED_MAX} (got {seed})")
    if out_dir is not None and out_dir.exists() and not out_dir.is_dir():
        fail(f"--out {out_dir} is an existing file; give a folder path")
    if not 0 < port < 65536:
        fail(f"--port must be 1–65535 (got {port})")
    if not 0 < speed <= 100:
        fail(f"--speed must be > 0 and <= 100 (got {speed})")
    from skyemu.analysis.style import parse_formats

    try:
        formats = parse_formats(plot_format)
    except ValueError as e:
        fail(f"--plot-format: {e}")
    options: dict = {"pcap": pcap}
    if mavlink:
        options["mavlink"] = True
        realtime = True  # MAVLink clients expect wall-clock time
    if network is not None:
        options["network"] = network.value
    if allow_apps:
        options["allow_apps"] = True
    if viewer:
        options["viewer"] = {"host": host, "port": port}
    overrides = _overrides(set_)
    options["provenance"] = {
        "entry": "cli",
        "command": ["skyemu", *sys.argv[1:]],
        "scenario_file": str(scenario),
        "overrides": overrides,
    }
    scn, warnings = _load_set(scenario, overrides)
    if options.get("network") == "emu":  # "network.emulation is only used in emulated mode": it is used now
        warnings = [w for w in warnings if w.path != "network.emulation"]
    _print_warnings(warnings, no_warnings)
    from skyemu.interop.config import mavlink_requested
    from skyemu.scenario.work import work_problems
    from skyemu.sim.simulation import Simulation

    if mavlink_requested(options, scn):
        realtime = True  # the scenario's mavlink section: clients expect wall-clock time too

    if duration is not None:
        for p in work_problems(scn, duration=duration):
            fail(str(p))
    talk = not quiet
    with Interrupts() as signals:  # first SIGINT/SIGTERM interrupts, later ones wait for the folder
        try:
            with status(PREPARING, err) if talk else _nop():
                sim = Simulation(
                    scn, out_dir=out_dir, realtime=realtime, speed=speed, seed=seed, duration=duration,
                    options=options, overwrite=overwrite,
                )  # fmt: skip
        except KeyboardInterrupt:
            fail("interrupted during set-up; nothing was written", code=130)
        except (SetupError, ValueError) as e:
            fail(str(e))
        except OSError as e:
            fail(f"cannot create the run folder: {e.strerror or e}")
        summary, error = _run(sim, scn.name, quiet)
        interrupted = bool(signals.received) or summary.get("status") == "interrupted"
    if error is not None:
        err.print(f"[bold red]error:[/] {escape(error)}", highlight=False)
        if sim.run_dir is not None:
            err.print(f"the run folder is finalised up to then (status failed): {escape(str(sim.run_dir))}")
        raise typer.Exit(2)
    if plots and scn.outputs.plots and sim.run_dir is not None and not interrupted:
        try:  # SIGTERM as well as Ctrl-C stops the plots with the message below (the folder is final)
            with Interrupts(), status("drawing the plots…", err) if talk else _nop():
                _plots(sim.run_dir, formats)
        except KeyboardInterrupt:
            fail(f"plots interrupted; the run folder is complete (skyemu plot {sim.run_dir} redraws)", 130)
    if as_json:
        print(json.dumps({"run_dir": str(sim.run_dir), **summary}, default=str))
    else:
        if not quiet and summary.get("vehicles"):
            _summary_table(summary)
        out.print(f"results: {sim.run_dir}", markup=False, highlight=False)
    if interrupted:
        err.print(
            f"[yellow]interrupted at t = {summary.get('t_end_s', 0.0):.2f} s; the run folder is complete up "
            "to then (skyemu plot RUN draws it)"
        )
        raise typer.Exit(130)


PREPARING = "preparing the run: world, extensions, numba kernels (compiled on the first run)…"


def _run(sim: Any, name: str, quiet: bool) -> tuple[dict, str | None]:
    """Run ``sim`` to its end; returns (summary, error message or None). A KeyboardInterrupt (or SIGTERM)
    ends the run early with a finalised folder; an error stops it with status ``failed``."""
    from skyemu.sim.guard import NonFiniteStateError

    try:
        sim.step(1)  # the first step compiles the kernels not yet in the numba cache
        if quiet:
            return sim.run(), None
        with RunProgress(name, sim.duration, err) as bar:
            return sim.run(progress=bar.update), None
    except KeyboardInterrupt:
        return _closed(sim, None), None
    except NonFiniteStateError as e:
        return _closed(sim, e), str(e)
    except SetupError as e:  # a stage the run cannot go on without failed (e.g. the emulated medium died)
        return _closed(sim, e), str(e)
    except OSError as e:
        why = "the disk is full" if e.errno == errno.ENOSPC else (e.strerror or str(e))
        where = f" ({e.filename})" if e.filename else ""
        msg = f"cannot write the run folder: {why}{where}; what was flushed before stays readable"
        return _closed(sim, e), msg
    except Exception as e:  # a stage that fails fails the run loudly, with the folder marked failed
        return _closed(sim, e), f"the run failed at t = {sim.t:.3f} s: {type(e).__name__}: {e}"


def _closed(sim: Any, error: BaseException | None) -> dict:
    """The summary of a run that stopped on ``error`` (None: an interrupt). Usually ``run`` has closed it
    already (closing again is a no-op); a close error is reported by the caller already."""
    if not sim.closed:
        sim.interrupted = True
        if error is not None and sim.failure is None:
            sim.failure = f"{type(error).__name__}: {error}"
    try:
        return sim.close()
    except Exception:
        return getattr(sim, "_summary", None) or {}


def _plots(run_dir: Path, formats: tuple[str, ...] = ("png",)) -> None:
    try:
        from skyemu.analysis.plots import plot_run
    except ImportError:
        return
    plot_run(run_dir, formats)


def _nop():
    import contextlib

    return contextlib.nullcontext()


def _summary_table(summary: dict) -> None:
    t = Table(title=escape(f"{summary['scenario']}: {summary['t_end_s']:.1f} s simulated"))
    for col in (
        "vehicle",
        "distance m",
        "final battery %",
        "energy Wh",
        "max speed m/s",
        "collisions",
        "task",
    ):
        t.add_column(col, justify="right" if col != "vehicle" else "left")
    for name, v in summary["vehicles"].items():
        bat = v["final_battery_pct"]
        t.add_row(
            escape(name),
            f"{v['distance_m']:.1f}",
            "-" if bat is None else f"{bat:.1f}",
            f"{v['energy_wh']:.2f}",
            f"{v['max_speed_m_s']:.2f}",
            str(v["collisions"]),
            escape(str(v["final_task"])),
        )
    out.print(t)


@app.command()
def plot(
    run_dir: Annotated[Path | None, typer.Argument(help="a run folder", metavar="RUN_DIR")] = None,
    fmt: Annotated[str, typer.Option("--format", help="comma-separated file formats: png, pdf, svg")] = "png",
    coverage_altitude: Annotated[
        float | None,
        typer.Option(help="altitude z (m) of the second coverage map (default: the drones' median)"),
    ] = None,
    power_curve: Annotated[
        Path | None, typer.Option("--power-curve", help="scenario file: draw its drones' power vs airspeed")
    ] = None,
    output: Annotated[Path | None, typer.Option("--output", "-o", help="PNG for --power-curve")] = None,
) -> None:
    """(Re)draw the plots of a run into RUN_DIR/plots/ (each figure in each --format; a folder left by a
    killed run is recovered first), or (--power-curve SCENARIO) the level-flight power-versus-airspeed
    curve of each drone group."""
    if power_curve is not None:
        scn, warnings = _load(power_curve)
        _print_warnings(warnings)
        from skyemu.analysis.plots_power import plot_power_curve

        target = output if output is not None else Path(f"{power_curve.stem}_power_curve.png")
        if not target.parent.is_dir():
            fail(f"{target.parent} is not a folder: give --output a path in an existing folder")
        try:
            out.print(str(plot_power_curve(scn, target)))
        except ValueError as e:
            fail(f"{power_curve}: {e}")
        return
    if run_dir is None:
        fail("give a run folder, or --power-curve SCENARIO")
    _finished(run_dir)
    from skyemu.analysis.plots import plot_run
    from skyemu.analysis.style import parse_formats

    try:
        formats = parse_formats(fmt)
    except ValueError as e:
        fail(f"--format: {e}")
    for p in plot_run(run_dir, formats, coverage_height_m=coverage_altitude):
        out.print(str(p), markup=False, highlight=False)


def _finished(run_dir: Path) -> None:
    """Make sure ``run_dir`` is a finalised run folder: recover it first if a killed run left it (the
    telemetry flushed so far is kept); fail with exit 2 if it is not a run folder or a run still holds it."""
    from skyemu.sim.runfolder import is_live, needs_recovery, recover

    if not run_dir.is_dir() or not (run_dir / "scenario.resolved.json").is_file():
        fail(f"{run_dir} is not a run folder (no scenario.resolved.json)")
    if is_live(run_dir):
        fail(f"{run_dir} belongs to a run that is still going; wait for it to finish")
    if needs_recovery(run_dir):
        try:
            rec = recover(run_dir)
        except (SetupError, OSError) as e:
            fail(f"cannot recover {run_dir}: {e}")
        err.print(
            f"[yellow]recovered:[/] {escape(str(run_dir))} was left by a killed run; marked {rec.status}"
            + (f", telemetry up to t = {rec.t_last_s:.2f} s" if rec.t_last_s is not None else ""),
            highlight=False,
        )
    if not (run_dir / "telemetry.parquet").is_file():
        fail(f"{run_dir} has no telemetry (the run stopped before its first flush)")


@app.command()
def recover(
    run_dir: Annotated[Path, typer.Argument(help="a run folder left by a killed run", metavar="RUN_DIR")],
) -> None:
    """Finalise a run folder left by a killed run (SIGKILL, power loss): merge the flushed telemetry and
    network parts, drop a half-written event line, mark it interrupted. Exit 2 if a run still holds it."""
    from skyemu.sim.runfolder import recover as recover_folder

    try:
        rec = recover_folder(run_dir)
    except (SetupError, OSError) as e:
        fail(str(e))
    if not rec.changed:
        out.print(f"{run_dir}: nothing to recover (status {rec.status})", markup=False, highlight=False)
        return
    out.print(
        f"{run_dir}: status {rec.status}"
        + (f"; merged {', '.join(rec.merged)}" if rec.merged else "")
        + (f"; telemetry up to t = {rec.t_last_s:.2f} s" if rec.t_last_s is not None else "")
        + ("; dropped a half-written event line" if rec.events_truncated else ""),
        markup=False,
        highlight=False,
    )


@net_app.command("link")
def net_link(
    distance: Annotated[str, typer.Option(help="comma-separated distances, m (e.g. 1,10,100)")],
    model: Annotated[
        PropagationModel, typer.Option(help="propagation model (Mininet-WiFi spelling)")
    ] = PropagationModel.logDistance,
    exp: Annotated[float | None, typer.Option(help="path-loss exponent")] = None,
    txpower: Annotated[float, typer.Option(help="transmit power, dBm")] = 14.0,
    gain: Annotated[float, typer.Option(help="antenna gain, dBi")] = 5.0,
    freq: Annotated[float, typer.Option(help="carrier frequency, GHz")] = 2.412,
    noise: Annotated[float, typer.Option(help="noise floor, dBm")] = -91.0,
    compat: Annotated[Compat | None, typer.Option(help="Mininet-WiFi's truncated RSSI and range")] = None,
) -> None:
    """Link budget over the channel model: prints {"range_m": R, "rows": [...]} as JSON."""
    try:
        dists = [float(x) for x in distance.split(",") if x.strip()]
    except ValueError:
        fail(f"--distance must be numbers separated by commas (got {distance!r})")
    try:
        from skyemu.net.linkbudget import link_budget
    except ImportError:
        fail("the channel model is not installed in this build")
    kw = {"exp": exp} if exp is not None else {}
    try:
        res = link_budget(
            model.value,
            dists,
            txpower_dbm=txpower,
            gain_dbi=gain,
            freq_ghz=freq,
            noise_dbm=noise,
            compat=None if compat is None else compat.value,
            **kw,
        )
    except ValueError as e:
        fail(str(e))
    print(json.dumps(res, indent=2))


@net_app.command("cleanup")
def net_cleanup(
    run: Annotated[
        str | None, typer.Option("--run", help="run id (6 hex digits); default: every dead run")
    ] = None,
    kill_strays: Annotated[
        bool, typer.Option(help="also kill processes left in the run's namespaces")
    ] = False,
) -> None:
    """Remove what a crashed emulated run left (namespaces, interfaces, processes, cgroups), from its
    manifest — never by a broad name match. Without --run: every indexed run whose owner is gone."""
    import os
    import re

    if os.geteuid() != 0:
        fail("skyemu net cleanup needs root (it removes network namespaces); run it with sudo")
    if run is not None and not re.fullmatch(r"[0-9a-f]{6}", run):
        fail(f"--run must be a run id of 6 hex digits (got {run!r})")
    from skyemu.net.emu import cleanup

    try:
        reports = cleanup(run, kill_strays=kill_strays)
    except (LookupError, ValueError) as e:
        fail(str(e))
    if not reports:
        out.print("nothing to clean")
    for r in reports:
        if r.already_cleaned:  # a second pass over a run's tombstone
            out.print(
                f"run {r.run_id} (already cleaned): {len(r.killed)} process(es) killed"
                + (f", {len(r.netns_removed)} kept namespace(s) released" if r.netns_removed else "")
                + (f"; {len(r.strays)} stray process(es) left (use --kill-strays)" if r.strays else "")
            )
            for e in r.errors:
                err.print(f"[yellow]warning:[/] {e}", highlight=False)
            continue
        out.print(
            f"run {r.run_id}: {len(r.netns_removed)} namespace(s), {len(r.interfaces_removed)} interface(s), "
            f"{len(r.killed)} process(es), {len(r.cgroups_removed)} cgroup(s) removed"
            + (f"; {len(r.strays)} stray process(es) left (use --kill-strays)" if r.strays else "")
        )
        for e in r.errors:
            err.print(f"[yellow]warning:[/] {escape(str(e))}", highlight=False)


@net_app.command("exec", context_settings={"allow_extra_args": True, "ignore_unknown_options": True})
def net_exec(
    ctx: typer.Context,
    node: Annotated[str, typer.Argument(help="node name, e.g. DRO001A or a base station name")],
    run: Annotated[
        str | None, typer.Option("--run", help="run id when several emulated runs are live")
    ] = None,
) -> None:
    """Run a command inside a live emulated run's node: skyemu net exec DRO001A -- ping -c 3 10.0.0.1"""
    import os

    cmd = [a for a in ctx.args if a != "--"] if ctx.args[:1] == ["--"] else list(ctx.args)
    if not cmd:
        fail("give the command after --, e.g. skyemu net exec DRO001A -- ip addr")
    if os.geteuid() != 0:
        fail("skyemu net exec needs root (it enters a network namespace); run it with sudo")
    _entry, ns = _live_run(node, run)
    if Path(f"/etc/netns/{ns}").is_dir():  # the node's hosts file and /sys (ip netns exec)
        os.execvp("ip", ["ip", "netns", "exec", ns, *cmd])
    os.execvp("nsenter", ["nsenter", f"--net=/run/netns/{ns}", "--", *cmd])


@net_app.command("shell")
def net_shell(
    run: Annotated[
        str | None, typer.Option("--run", help="run id when several emulated runs are live")
    ] = None,
) -> None:
    """Interactive prompt over a live emulated run, Mininet style: `DRO001A ping -c 3 bs1` (node names are
    replaced by their IPs), `nodes`, `iw NODE`, tab completion of node names, `exit`."""
    import contextlib
    import os

    from skyemu.net.emu.manifest import read_index
    from skyemu.net.emu.shell import NodeShell

    if os.geteuid() != 0:
        fail("skyemu net shell needs root (it enters network namespaces); run it with sudo")
    live = [e for e in read_index() if run is None or e["run_id"] == run]
    if not live:
        which = f" {run}" if run else ""
        fail(f"no live emulated run{which}; start one with: skyemu run SCENARIO --network emu")
    if len(live) > 1:
        ids = ", ".join(e["run_id"] for e in live)
        fail(f"several emulated runs are live ({ids}); choose one with --run")
    try:
        nodes = json.loads(Path(live[0]["manifest"]).read_text())["nodes"]
    except (OSError, ValueError, KeyError):
        fail(f"run {live[0]['run_id']} has no node list yet; try again in a second")
    with contextlib.suppress(ImportError):
        import readline  # noqa: F401  (line editing and tab completion on a terminal)
    with contextlib.suppress(KeyboardInterrupt):
        NodeShell(nodes, Path(live[0]["manifest"]).parent).cmdloop()


def _live_run(node: str, run: str | None) -> tuple[dict, str]:
    """(index entry, namespace) of the one live emulated run that has ``node``; fails clearly otherwise."""
    from skyemu.net.emu.manifest import netns_name, read_index

    live = [e for e in read_index() if run is None or e["run_id"] == run]
    hits = [e for e in live if Path(f"/run/netns/{netns_name(e['run_id'], node)}").exists()]
    if not hits:
        fail(
            f"no live emulated run has a node {node!r}"
            + (f" (run {run})" if run else "")
            + "; start one with: skyemu run SCENARIO --network emu"
        )
    if len(hits) > 1:
        fail(f"node {node!r} exists in runs {', '.join(e['run_id'] for e in hits)}; choose one with --run")
    return hits[0], netns_name(hits[0]["run_id"], node)


@net_app.command("iw")
def net_iw(
    node: Annotated[str, typer.Argument(help="node name, e.g. DRO001A or a base station name")],
    what: Annotated[
        str, typer.Argument(help="link or station (default: link for a vehicle, station dump for a station)")
    ] = "",
    run: Annotated[
        str | None, typer.Option("--run", help="run id when several emulated runs are live")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="print the node's JSON record")] = False,
) -> None:
    """What `iw dev wlan0 link` / `station dump` would show in a live emulated run's node (signal, rates,
    associated stations, counters), from the channel and the medium (updated about once a second)."""
    from skyemu.net.emu.iw import format_link, format_station_dump, iw_path

    if what not in ("", "link", "station"):
        fail(f"give link or station after the node name (got {what!r})")
    entry, _ns = _live_run(node, run)
    path = iw_path(Path(entry["manifest"]).parent)
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        fail(f"run {entry['run_id']} has not written {path} yet; try again in a second")
    if node not in doc["nodes"]:
        fail(f"node {node!r} is not in {path}")
    if as_json:
        out.print_json(json.dumps({"t": doc["t"], **doc["nodes"][node]}))
        return
    station = what == "station" or (what == "" and doc["nodes"][node]["base_station"])
    print(format_station_dump(doc, node) if station else format_link(doc, node))


@app.command()
def view(
    run_dir: Annotated[Path, typer.Argument(help="a run folder (made by skyemu run)")],
    host: Annotated[
        str, typer.Option(help="viewer address (127.0.0.1 unless you need it elsewhere)")
    ] = "127.0.0.1",
    port: Annotated[int, typer.Option(help="viewer port")] = 8080,
) -> None:
    """Replay a finished run in the browser: timeline slider, play/pause, speed (Ctrl-C to stop)."""
    if not 0 < port < 65536:
        fail(f"--port must be 1–65535 (got {port})")
    _finished(run_dir)
    try:
        import contextlib

        from skyemu.viewer.replay import Replay

        replay = Replay(run_dir, host=host, port=port)
    except SetupError as e:
        fail(str(e))
    out.print(f"replay of {run_dir}: {replay.url}  (Ctrl-C to stop)", markup=False, highlight=False)
    with contextlib.suppress(KeyboardInterrupt):
        replay.serve_forever()


def main() -> None:  # pragma: no cover - console entry
    """Entry point used by ``python -m skyemu``."""
    sys.exit(app())


@app.command()
def sweep(
    scenario: Annotated[Path, typer.Argument(help="scenario JSON file")],
    param: Annotated[
        list[str] | None,
        typer.Option("--param", help="KEY=V1,V2,… or KEY=range(a,b,step) / linspace(a,b,n) (repeatable)"),
    ] = None,
    grid: Annotated[
        Path | None, typer.Option(help="grid file (JSON or YAML): parameters, seeds, set")
    ] = None,
    seeds: Annotated[str | None, typer.Option(help="seeds: 0-9, 0,3,7 (default: the scenario's)")] = None,
    out_dir: Annotated[
        Path | None,
        typer.Option("--out", help="sweep folder, default sweeps/<scenario name> (rerun to resume)"),
    ] = None,
    workers: Annotated[int | None, typer.Option(help="runs at once (default: one per core)")] = None,
    backend: Annotated[str, typer.Option(help="local (process pool) or ray")] = "local",
    address: Annotated[
        str | None,
        typer.Option(help="Ray cluster to join: auto or HOST:PORT (default: a local Ray instance)"),
    ] = None,
    duration: Annotated[
        float | None, typer.Option(help="simulated seconds per run (overrides the scenario)")
    ] = None,
    timeout: Annotated[
        float | None, typer.Option(help="wall seconds per run before it is stopped as failed")
    ] = None,
    set_: Annotated[list[str] | None, typer.Option("--set", help=SET_HELP)] = None,
) -> None:
    """Run a scenario over parameter combinations × seeds; one run folder each, DIR/results.parquet."""
    from skyemu.campaigns.campaign import Sweep
    from skyemu.campaigns.sweep import SweepError, SweepSpec, load_grid, parse_param, parse_seeds

    if backend not in ("local", "ray"):
        fail(f"--backend must be local or ray (got {backend!r})")
    if address is not None and backend != "ray":
        fail("--address joins a Ray cluster; add --backend ray")
    if workers is not None and workers < 1:
        fail(f"--workers must be ≥ 1 (got {workers})")
    if out_dir is None:
        out_dir = Path("sweeps") / scenario.stem
    for name, v in (("--duration", duration), ("--timeout", timeout)):
        if v is not None and not v > 0:
            fail(f"{name} must be > 0 s (got {v})")
    try:
        g = load_grid(grid) if grid is not None else {"parameters": {}}
        params: dict = dict(g["parameters"])
        for text in param or []:
            key, values = parse_param(text)
            params[key] = values
        seed_list = parse_seeds(seeds) if seeds is not None else g.get("seeds")
        fixed = {**g.get("set", {}), **_overrides(set_)}
        if seed_list is None:
            from skyemu.campaigns.overrides import read_data

            seed_list = [int(read_data(scenario).get("seed", 0))]
        spec = SweepSpec(
            scenario=scenario,
            parameters=params,
            seeds=seed_list,
            fixed=fixed,
            duration=duration if duration is not None else g.get("duration"),
            timeout=timeout,
        )
        campaign = Sweep(spec, out_dir, command=["skyemu", *sys.argv[1:]])
    except SweepError as e:
        fail(str(e))
    except ScenarioError as e:
        err.print(f"[bold red]{scenario}: {len(e.problems)} problem(s)[/]", highlight=False)
        for p in e.problems:
            err.print(f"  {p}", highlight=False, markup=False)
        raise typer.Exit(2) from None
    try:
        if backend == "ray":
            from skyemu.campaigns.ray_backend import RayBackend

            runner = RayBackend(address=address, workers=workers)
        else:
            from skyemu.campaigns.local import LocalBackend

            runner = LocalBackend(workers)
    except SweepError as e:
        fail(str(e))
    from skyemu.campaigns.progress import SweepProgress

    with Interrupts():  # SIGTERM stops the sweep like Ctrl-C
        try:
            with SweepProgress(f"{scenario.stem} sweep") as progress:
                info = campaign.run(runner, progress=progress)
        except KeyboardInterrupt:
            try:
                c = json.loads((out_dir / "sweep.json").read_text())["counts"]
                done = f"{c['ok']} ok, {c['failed']} failed, {c['missing']} not run; "
            except (OSError, ValueError, KeyError):
                done = ""
            err.print(
                f"[yellow]interrupted: {done}results.parquet holds the finished runs; rerun the same command "
                "to resume",
                highlight=False,
            )
            raise typer.Exit(130) from None
        except SweepError as e:
            fail(str(e))
    c = info["counts"]
    out.print(
        f"{c['ok']}/{c['total']} runs ok, {c['failed']} failed ({c['skipped_already_done']} already done); "
        f"results: {out_dir / 'results.parquet'}",
        highlight=False,
    )
    if c["failed"]:
        raise typer.Exit(1)


@app.command()
def report(
    sweep_dir: Annotated[Path, typer.Argument(help="a sweep folder (made by skyemu sweep)")],
    y: Annotated[
        list[str] | None,
        typer.Option("--y", help="metric column (repeatable; default: delivery time, PDR, Wh/kg)"),
    ] = None,
    x: Annotated[str | None, typer.Option("--x", help="parameter on the x axis (default: the first)")] = None,
    hue: Annotated[
        str | None, typer.Option("--hue", help="parameter grouping the lines (default: the second)")
    ] = None,
    out_dir: Annotated[Path | None, typer.Option("--out", help="output folder (default DIR/report)")] = None,
    list_: Annotated[
        bool, typer.Option("--list", help="list the parameter and metric columns and exit")
    ] = False,
) -> None:
    """Figures (PNG, PDF): a metric against a parameter, mean and 95 % CI over seeds; CSV/Markdown tables."""
    from skyemu.analysis.report import ReportError, columns
    from skyemu.analysis.report import report as make_report

    try:
        if list_:
            params, metrics = columns(sweep_dir)
            out.print("parameters: " + (", ".join(params) or "-"), highlight=False)
            out.print("metrics:\n  " + "\n  ".join(metrics), highlight=False)
            return
        files = make_report(sweep_dir, y=y, x=x, hue=hue, out_dir=out_dir)
    except ReportError as e:
        fail(str(e))
    for p in files:
        out.print(str(p), highlight=False)
