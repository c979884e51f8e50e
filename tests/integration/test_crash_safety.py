"""Crash-safe outputs: SIGKILL at a random moment, signals at any moment (twice within milliseconds),
concurrent runs into one folder, recovery by ``skyemu recover`` and automatically by ``skyemu plot``."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest
from tests.integration.crash_helpers import (
    assert_consistent,
    busy_scenario,
    events,
    n_parts,
    read_telemetry,
    start_run,
    wait_for,
)

from skyemu.sim.runfolder import read_status

pytestmark = pytest.mark.slow
FLUSH_S = 5.0  # outputs.flushInterval of the scenario (default)
TELEMETRY_DT = 0.1  # s, 10 Hz


def _text(r: subprocess.CompletedProcess) -> str:
    """stdout + stderr with rich's line wrapping undone."""
    return " ".join((r.stdout + " " + r.stderr).split())


def _skyemu(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "skyemu", *args], capture_output=True, text=True, timeout=300
    )


def test_sigkill_keeps_everything_up_to_the_last_flush(tmp_path):
    scn = busy_scenario(tmp_path)
    out = tmp_path / "run"
    proc = start_run(scn, out)
    try:
        wait_for(lambda: n_parts(out) >= 1)
        time.sleep(random.uniform(0.0, 4.0))  # a random moment of the run
        proc.kill()
    finally:
        proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    # readable without the process that wrote it, before any recovery: pyarrow and pandas
    tel = read_telemetry(out)
    t_tel = float(pd.Series(tel.column("t").to_numpy()).max())
    frame = pd.read_parquet(out / "telemetry.parquet.parts")
    assert len(frame) == tel.num_rows and frame["t"].max() == t_tel
    assert frame[["x", "y", "z", "battery_pct"]].notna().all().all()
    t_event = max(e["t"] for e in events(out))
    # telemetry lost at most one flush interval behind the last event; events (status reports lost in street
    # canyons, tasks) come every few simulated seconds, so telemetry may also be ahead of the last one
    assert t_event - FLUSH_S - TELEMETRY_DT - 1e-6 <= t_tel <= t_event + FLUSH_S + TELEMETRY_DT
    net = read_telemetry_log(out, "network")
    assert net.num_rows > 0 and float(net.column("t").to_numpy().max()) >= t_event - FLUSH_S - 0.2
    # plot recovers the folder first, then draws it
    r = _skyemu("plot", str(out))
    assert r.returncode == 0, r.stderr
    assert "recovered" in _text(r) and (out / "plots").is_dir()
    assert assert_consistent(out) == "interrupted"
    assert read_status(out)["t_last_flush_s"] == pytest.approx(t_tel)
    assert pd.read_parquet(out / "telemetry.parquet")["t"].max() == t_tel
    r = _skyemu("recover", str(out))
    assert r.returncode == 0 and "nothing to recover" in _text(r)


def read_telemetry_log(out, name):
    import pyarrow.dataset as ds
    import pyarrow.parquet as pq

    f = out / f"{name}.parquet"
    return pq.read_table(f) if f.exists() else ds.dataset(str(out / f"{name}.parquet.parts")).to_table()


def test_recover_command_on_a_killed_run_and_on_a_live_run(tmp_path):
    scn = busy_scenario(tmp_path)
    out = tmp_path / "run"
    proc = start_run(scn, out)
    try:
        wait_for(lambda: n_parts(out) >= 1)
        r = _skyemu("recover", str(out))  # the run still holds the folder
        assert r.returncode == 2 and "still going" in _text(r)
        r = _skyemu("plot", str(out))
        assert r.returncode == 2 and "still going" in _text(r)
        proc.kill()
    finally:
        proc.wait(timeout=60)
    r = _skyemu("recover", str(out))
    assert r.returncode == 0, r.stderr
    assert "status interrupted; merged network.parquet, telemetry.parquet" in _text(r)
    assert assert_consistent(out) == "interrupted"


@pytest.mark.parametrize(
    ("first", "second"), [(signal.SIGINT, signal.SIGINT), (signal.SIGTERM, signal.SIGINT)]
)
def test_two_signals_within_milliseconds_leave_a_final_folder(tmp_path, first, second):
    scn = busy_scenario(tmp_path)
    out = tmp_path / "run"
    proc = start_run(scn, out)
    wait_for(lambda: n_parts(out) >= 1)
    os.kill(proc.pid, first)
    time.sleep(0.002)
    os.kill(proc.pid, second)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert assert_consistent(out) == "interrupted"
    assert read_telemetry(out).num_rows > 0


def test_signals_at_random_moments_from_set_up_to_close(tmp_path):
    """SIGTERM (then SIGINT 1 ms later) anywhere from process start to exit: the folder is absent (set-up
    undone) or final, never half made."""
    scn = busy_scenario(tmp_path, duration=4.0)
    rng = random.Random(12)
    seen = set()
    for k in range(4):
        out = tmp_path / f"run{k}"
        proc = start_run(scn, out)
        time.sleep(rng.uniform(0.2, 6.0))
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGTERM)
            time.sleep(0.001)
            if proc.poll() is None:
                os.kill(proc.pid, signal.SIGINT)
        _, stderr = proc.communicate(timeout=120)
        assert "Traceback" not in stderr, stderr
        state = assert_consistent(out)
        if proc.returncode < 0:  # killed by the signal's default action: before skyemu took the signals
            # over (nothing made yet), or in the instant after the folder was final while Python exits
            assert proc.returncode == -signal.SIGTERM and state in ("absent", "completed"), stderr
        else:
            assert proc.returncode in (0, 130), stderr
        seen.add(state)
    assert seen <= {"absent", "interrupted", "completed"}


def test_concurrent_runs_into_one_folder(tmp_path):
    scn = busy_scenario(tmp_path, duration=3.0)
    out = tmp_path / "shared"
    procs = [start_run(scn, out) for _ in range(2)]
    results = [p.communicate(timeout=300) for p in procs]
    codes = sorted(p.returncode for p in procs)
    assert codes == [0, 2], results
    loser = results[[p.returncode for p in procs].index(2)][1]
    assert "in use by another run" in loser or "not empty" in loser
    assert "Traceback" not in loser
    assert assert_consistent(out) == "completed"
