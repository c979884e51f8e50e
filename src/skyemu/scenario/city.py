"""Seeded procedural city: a grid of blocks with box buildings, streets between them, trees along streets."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from skyemu.scenario.schema import Building, City, Tree


@dataclass(frozen=True)
class Street:
    """A straight street segment (for drawing): centre (x, y) m, size (sx, sy) m."""

    center: tuple[float, float]
    size: tuple[float, float]


@dataclass(frozen=True)
class CityLayout:
    """The expanded city."""

    buildings: list[Building]
    trees: list[Tree]
    streets: list[Street]
    extent: tuple[float, float, float, float]  #: xmin, ymin, xmax, ymax, m


def city_extent(city: City) -> tuple[float, float, float, float]:
    """Bounding rectangle of the city including its outer streets: (xmin, ymin, xmax, ymax), m."""
    pitch = city.blockSize + city.streetWidth
    x0, y0 = city.origin
    return (
        x0,
        y0,
        x0 + city.blocksX * pitch + city.streetWidth,
        y0 + city.blocksY * pitch + city.streetWidth,
    )


def generate_city(city: City) -> CityLayout:
    """Expand a :class:`City` into buildings, trees and streets (deterministic for ``city.seed``).

    Blocks of ``blockSize`` m are separated by streets of ``streetWidth`` m (streets also run round the
    outside). Each block holds a k×k grid of lots (``buildingsPerBlock`` = k²), each with one box building of
    uniform random height in [minHeight, maxHeight] and a random setback; trees stand on both sidewalks of
    every street every ``treeSpacing`` m.
    """
    rng = np.random.default_rng(city.seed)
    pitch = city.blockSize + city.streetWidth
    x0, y0 = city.origin
    k = round(np.sqrt(city.buildingsPerBlock))
    buildings: list[Building] = []
    for i in range(city.blocksX):
        for j in range(city.blocksY):
            bx = x0 + city.streetWidth + i * pitch
            by = y0 + city.streetWidth + j * pitch
            if k == 0:
                continue
            lot = city.blockSize / k
            for a in range(k):
                for b in range(k):
                    fill = rng.uniform(0.6, 0.85)
                    h = rng.uniform(city.minHeight, city.maxHeight)
                    cx = bx + (a + 0.5) * lot
                    cy = by + (b + 0.5) * lot
                    buildings.append(
                        Building(
                            name=f"bld_{i}_{j}_{a}{b}",
                            center=(float(cx), float(cy)),
                            size=(float(lot * fill), float(lot * fill), float(h)),
                        )
                    )
    xmin, ymin, xmax, ymax = city_extent(city)
    streets: list[Street] = []
    for i in range(city.blocksX + 1):
        cx = x0 + city.streetWidth / 2 + i * pitch
        streets.append(Street(center=(cx, (ymin + ymax) / 2), size=(city.streetWidth, ymax - ymin)))
    for j in range(city.blocksY + 1):
        cy = y0 + city.streetWidth / 2 + j * pitch
        streets.append(Street(center=((xmin + xmax) / 2, cy), size=(xmax - xmin, city.streetWidth)))
    trees: list[Tree] = []
    if city.treeSpacing > 0:
        side = city.streetWidth / 2 - 1.5  # sidewalk line, m from the street axis
        for s in streets[: city.blocksX + 1]:  # north-south streets
            for y in np.arange(ymin + city.streetWidth + 5, ymax - city.streetWidth, city.treeSpacing):
                if _between_blocks(y - y0, pitch, city.streetWidth):
                    for sx in (-side, side):
                        trees.append(_tree(rng, s.center[0] + sx, float(y)))
        for s in streets[city.blocksX + 1 :]:  # east-west streets
            for x in np.arange(xmin + city.streetWidth + 5, xmax - city.streetWidth, city.treeSpacing):
                if _between_blocks(x - x0, pitch, city.streetWidth):
                    for sy in (-side, side):
                        trees.append(_tree(rng, float(x), s.center[1] + sy))
    return CityLayout(buildings=buildings, trees=trees, streets=streets, extent=(xmin, ymin, xmax, ymax))


def _between_blocks(u: float, pitch: float, street: float) -> bool:
    """True where coordinate ``u`` (from the city origin) lies along a block, not in a crossing."""
    r = u % pitch
    return street + 2.0 < r < pitch - 2.0


def _tree(rng: np.random.Generator, x: float, y: float) -> Tree:
    h = float(rng.uniform(6.0, 10.0))
    return Tree(pos=(x, y), height=h, crownRadius=float(rng.uniform(1.8, 2.8)))
