"""The compiled-world cache: a second compile of the same scenario loads the first one's model, which runs the
same; a different world or compiler gets a new entry; the cache can be switched off; bad entries recompile."""

from __future__ import annotations

import numpy as np
import pytest
from tests.conftest import make_scenario

from skyemu.model import cache
from skyemu.model.world import compile_world
from skyemu.sim import Simulation


@pytest.fixture
def folder(tmp_path, monkeypatch):
    monkeypatch.setenv("SKYEMU_WORLD_CACHE", str(tmp_path / "worlds"))
    monkeypatch.setattr(cache, "MIN_BODIES", 1)  # cache even this small world
    return tmp_path / "worlds"


def _entries(folder):
    return sorted(folder.glob("*.pkl")) if folder.exists() else []


def test_second_compile_is_the_cached_model_and_flies_the_same(folder):
    scn = make_scenario()
    first = compile_world(scn)
    assert len(_entries(folder)) == 1
    again = compile_world(scn)
    assert again is not first and again.scenario is scn
    assert again.mj.nbody == first.mj.nbody and again.mj.narena == first.mj.narena
    assert np.array_equal(again.mj.geom_size, first.mj.geom_size)
    assert np.array_equal(again.spawn_pos_w, first.spawn_pos_w) and again.names == first.names
    runs = []
    for model in (first, again):
        sim = Simulation(scn, record=False, model=model)
        sim.run(until=2.0)
        runs.append(sim.state.pos_w.copy())
    assert np.array_equal(runs[0], runs[1])


def test_another_world_gets_another_entry(folder):
    compile_world(make_scenario())
    moved = make_scenario(seed=12345)
    assert cache.world_key(moved) != cache.world_key(make_scenario())
    compile_world(moved)
    assert len(_entries(folder)) == 2


def test_cache_off_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.setattr(cache, "MIN_BODIES", 1)
    monkeypatch.setenv("SKYEMU_WORLD_CACHE", "off")
    assert cache.cache_dir() is None
    compile_world(make_scenario())
    monkeypatch.setenv("SKYEMU_WORLD_CACHE", str(tmp_path / "w"))
    monkeypatch.setattr(cache, "MIN_BODIES", 10**9)  # a small world: not cached
    compile_world(make_scenario())
    assert not (tmp_path / "w").exists()


def test_a_corrupt_entry_is_recompiled_and_replaced(folder):
    scn = make_scenario()
    compile_world(scn)
    (entry,) = _entries(folder)
    entry.write_bytes(b"not a pickle")
    wm = compile_world(scn)
    assert wm.mj.nbody > 1 and entry.stat().st_size > 100


def test_only_the_most_recent_entries_are_kept(folder, monkeypatch):
    monkeypatch.setattr(cache, "KEEP", 2)
    for seed in (1, 2, 3):
        compile_world(make_scenario(seed=seed))
    assert len(_entries(folder)) == 2
