"""Provenance: every run folder records version, environment, command, seed, times and the scenario hash."""

from __future__ import annotations

import datetime as dt_
import json
import platform

from tests.conftest import SCENARIOS

import skyemu
from skyemu.provenance import scenario_hash, version


def _cli(args):
    from tests.campaign_helpers import skyemu

    return skyemu(*args)


def test_run_json_and_summary_provenance(tmp_path):
    out = tmp_path / "run"
    summary = skyemu.run(SCENARIOS / "first.json", overrides={"seed": 5}, duration=2.0, out_dir=out)
    run = json.loads((out / "run.json").read_text())
    assert json.loads((out / "summary.json").read_text())["provenance"] == run == summary["provenance"]
    assert run["skyemu"]["version"] == version() == skyemu.__version__
    assert run["python"] == platform.python_version()
    assert {"mujoco", "numpy", "pydantic", "pyarrow"} <= set(run["dependencies"])
    assert run["platform"]["system"] == platform.system()
    assert run["entry"] == "api" and run["overrides"] == {"seed": 5} and run["seed"] == 5
    assert run["scenario_file"].endswith("first.json") and isinstance(run["command"], list)
    start = dt_.datetime.strptime(run["started_utc"], "%Y-%m-%dT%H:%M:%S.%fZ")
    end = dt_.datetime.strptime(run["ended_utc"], "%Y-%m-%dT%H:%M:%S.%fZ")
    assert run["wall_time_s"] > 0 and abs((end - start).total_seconds() - run["wall_time_s"]) < 0.05
    assert run["sim_time_s"] == 2.0
    # both are rounded to 4 decimals: compare the wall time the factor implies with the recorded one
    assert abs(2.0 / run["realtime_factor"] - run["wall_time_s"]) < 1.5e-4
    resolved = skyemu.load(SCENARIOS / "first.json", {"seed": 5, "duration": 2.0})
    assert run["scenario_hash"] == scenario_hash(resolved)


def test_scenario_hash_tracks_every_resolved_value():
    a = skyemu.load(SCENARIOS / "third.json")
    assert scenario_hash(a) == scenario_hash(skyemu.load(SCENARIOS / "third.json"))
    for change in ({"seed": 4}, {"world.baseStations[0].mastHeight": 30}, {"network.propagation.exp": 2.9}):
        assert scenario_hash(skyemu.load(SCENARIOS / "third.json", change)) != scenario_hash(a)


def test_cli_version():
    r = _cli(["--version"])
    assert r.returncode == 0 and (r.stdout + r.stderr).startswith(f"skyemu {version()}")
