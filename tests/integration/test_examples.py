"""Every example in examples/ runs (shortened where it allows)."""

from __future__ import annotations

import runpy

from tests.conftest import ROOT


def test_api_quickstart(tmp_path):
    mod = runpy.run_path(str(ROOT / "examples" / "api_quickstart.py"))
    summary = mod["main"](str(tmp_path / "run"))
    assert summary["completed"] and summary["vehicles"]["DRO001A"]["distance_m"] > 10
    assert (tmp_path / "run" / "telemetry.parquet").is_file()
