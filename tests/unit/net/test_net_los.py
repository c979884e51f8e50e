"""Building line of sight: grid sampling vs the exact slab check, wall counts, link losses."""

import numpy as np
import pytest

from skyemu.net.channel import (
    AIR_TO_GROUND_ENVIRONMENTS,
    BuildingGrid,
    PropagationConfig,
    Radio,
    compute_links,
    segment_box_crossings,
)


def one_building(yaw=0.0):
    # 20 x 20 x 30 m building centred at (50, 0), standing on the ground
    return np.array([[50.0, 0.0, 15.0]]), np.array([[10.0, 10.0, 15.0]]), np.array([yaw])


def city(seed=0, rotate=True):
    rng = np.random.default_rng(seed)
    xs, ys = np.meshgrid(np.arange(8) * 40.0 + 20, np.arange(8) * 40.0 + 20)
    b = xs.size
    half = np.column_stack([rng.uniform(5, 13, b), rng.uniform(5, 13, b), rng.uniform(5, 30, b)])
    center = np.column_stack([xs.ravel(), ys.ravel(), half[:, 2]])
    yaw = rng.uniform(-0.4, 0.4, b) if rotate else np.zeros(b)
    return center, half, yaw


def test_segment_through_one_building():
    grid = BuildingGrid(*one_building())
    a = np.array([[0.0, 0.0, 10.0], [0.0, 0.0, 40.0], [0.0, 30.0, 10.0], [50.0, 0.0, 10.0], [0.0, 0.0, 10.0]])
    b = np.array(
        [[100.0, 0.0, 10.0], [100.0, 0.0, 40.0], [100.0, 30.0, 10.0], [100.0, 0.0, 10.0], [30.0, 5, 5]]
    )
    blocked, walls = grid.los(a, b)
    assert blocked.tolist() == [True, False, False, True, False]
    assert walls.tolist() == [2, 0, 0, 1, 0]  # through / over / beside / from inside / short of it
    eb, ew = segment_box_crossings(a, b, *one_building())
    assert eb.tolist() == blocked.tolist() and ew.tolist() == walls.tolist()


def test_roof_and_steep_segments():
    grid = BuildingGrid(*one_building())
    # drone straight above the roof to a point beside the building: clear; down through the roof: blocked
    a = np.array([[50.0, 0.0, 100.0], [50.0, 0.0, 100.0], [45.0, 0.0, 31.0]])
    b = np.array([[50.0, 0.0, 31.0], [50.0, 0.0, 20.0], [80.0, 0.0, 31.0]])
    blocked, walls = grid.los(a, b)
    assert blocked.tolist() == [False, True, False]
    assert walls.tolist() == [0, 1, 0]


def test_elevated_box_and_touching_buildings():
    # a bridge deck 20-24 m above a road and two touching buildings of the same height
    center = np.array([[0.0, 0.0, 22.0], [100.0, 0.0, 10.0], [120.0, 0.0, 10.0]])
    half = np.array([[5.0, 30.0, 2.0], [10.0, 10.0, 10.0], [10.0, 10.0, 10.0]])
    grid = BuildingGrid(center, half)
    assert grid.elevated
    a = np.array([[-20.0, 0.0, 10.0], [-20.0, 0.0, 22.0], [80.0, 0.0, 5.0]])
    b = np.array([[20.0, 0.0, 10.0], [20.0, 0.0, 22.0], [140.0, 0.0, 5.0]])
    blocked, walls = grid.los(a, b)
    assert blocked.tolist() == [False, True, True]
    assert walls.tolist() == [0, 2, 4]  # under the deck / through it / through two touching buildings
    _, ew = segment_box_crossings(a, b, center, half)
    assert ew.tolist() == walls.tolist()


@pytest.mark.parametrize("rotate", [False, True])
def test_grid_agrees_with_exact_slab_check(rotate):
    center, half, yaw = city(rotate=rotate)
    grid = BuildingGrid(center, half, yaw, cell_size_m=1.0)
    rng = np.random.default_rng(7)
    k = 3000
    a = np.column_stack([rng.uniform(-20, 340, k), rng.uniform(-20, 340, k), rng.uniform(0, 70, k)])
    b = np.column_stack([rng.uniform(-20, 340, k), rng.uniform(-20, 340, k), rng.uniform(0, 70, k)])
    blocked, walls = grid.los(a, b)
    exact_blocked, exact_walls = segment_box_crossings(a, b, center, half, yaw)
    assert np.mean(blocked == exact_blocked) > 0.985
    assert np.mean(walls == exact_walls) > 0.94
    # disagreements are corners / roofs grazed by less than about a cell
    assert np.mean(np.abs(walls - exact_walls)) < 0.12
    assert np.max(np.abs(walls - exact_walls)) <= 4
    # a finer grid converges to the exact answer
    fine = BuildingGrid(center, half, yaw, cell_size_m=0.5)
    assert np.mean(fine.los(a, b)[1] == exact_walls) >= np.mean(walls == exact_walls) - 0.005


def test_chunked_tracing_gives_the_same_answer():
    center, half, yaw = city()
    rng = np.random.default_rng(4)
    a = np.column_stack([rng.uniform(0, 320, 500), rng.uniform(0, 320, 500), rng.uniform(0, 60, 500)])
    b = np.column_stack([rng.uniform(0, 320, 500), rng.uniform(0, 320, 500), rng.uniform(0, 60, 500)])
    whole = BuildingGrid(center, half, yaw).los(a, b)
    pieces = BuildingGrid(center, half, yaw, chunk_elems=512, max_samples=2000).los(a, b)
    assert np.array_equal(whole[0], pieces[0]) and np.array_equal(whole[1], pieces[1])


def test_los_matrix_all_pairs_is_symmetric():
    center, half, yaw = city()
    grid = BuildingGrid(center, half, yaw)
    rng = np.random.default_rng(1)
    p = np.column_stack([rng.uniform(0, 320, 40), rng.uniform(0, 320, 40), rng.uniform(2, 60, 40)])
    blocked, walls = grid.los_matrix(p)
    assert np.array_equal(blocked, blocked.T) and np.array_equal(walls, walls.T)
    assert not blocked.diagonal().any()
    pair_blocked, pair_walls = grid.los(p[3:4], p[17:18])
    assert blocked[3, 17] == pair_blocked[0] and walls[3, 17] == pair_walls[0]
    nm_blocked, _ = grid.los_matrix(p[:5], p[5:8])
    assert nm_blocked.shape == (5, 3) and np.array_equal(nm_blocked, blocked[:5, 5:8])


def test_building_lowers_rssi_by_nlos_and_wall_loss():
    grid = BuildingGrid(*one_building())
    bs = np.array([[0.0, 0.0, 10.0]])
    drones = np.array([[100.0, 0.0, 10.0], [100.0, 0.0, 50.0 + 0.0]])
    # same distance to the BS, one behind the building, one in the clear (compare at equal distance)
    drones[1] = [0.0, 100.0, 10.0]
    cfg = PropagationConfig(model="logDistance", nlos_extra_db=6.0, wall_loss_db=10.0)
    radio = Radio(n=2)
    free = compute_links(drones, bs, radio, Radio(n=1), cfg, None)
    walled = compute_links(drones, bs, radio, Radio(n=1), cfg, grid)
    assert walled.los[:, 0].tolist() == [False, True]
    assert walled.walls[:, 0].tolist() == [2, 0]
    assert free.rssi_dbm[0, 0] - walled.rssi_dbm[0, 0] == pytest.approx(6.0 + 2 * 10.0)
    assert free.rssi_dbm[1, 0] == pytest.approx(walled.rssi_dbm[1, 0])
    # air-to-ground: the NLoS branch replaces the LoS one, plus the walls
    env = AIR_TO_GROUND_ENVIRONMENTS["urban"]
    a2g = PropagationConfig(model="airToGround", environment="urban", wall_loss_db=10.0)
    t = compute_links(drones, bs, radio, Radio(n=1), a2g, grid)
    assert t.rssi_dbm[1, 0] - t.rssi_dbm[0, 0] == pytest.approx(env.eta_nlos_db - env.eta_los_db + 20.0)


def test_empty_and_invalid_inputs():
    grid = BuildingGrid(np.zeros((0, 3)), np.zeros((0, 3)))
    blocked, walls = grid.los(np.zeros((3, 3)), np.ones((3, 3)))
    assert not blocked.any() and not walls.any()
    with pytest.raises(ValueError):
        BuildingGrid(*one_building(), cell_size_m=0.0)
    with pytest.raises(ValueError):
        BuildingGrid(np.zeros((1, 3)), -np.ones((1, 3)))
    with pytest.raises(ValueError):
        BuildingGrid(*one_building()).los(np.zeros((2, 3)), np.zeros((3, 3)))
    assert BuildingGrid(*one_building()).building_at(
        np.array([[50.0, 0.0, 5.0], [0.0, 0.0, 5.0]])
    ).tolist() == [0, -1]
