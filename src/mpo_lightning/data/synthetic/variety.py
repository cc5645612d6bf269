"""Scene variety (``data.randomize.variety``): more layouts per category for the embedded world.

Written from the categories' definitions (docs/simulator.md: coast a road beside the sea with
few structures, forest a road through woods, parking_in a car park under a ceiling, parking_out
an open-air lot, residential houses of one to three storeys, urban the city centre) and the
variety a robot meets within one: dense and sparse stands, tracks and clearings; narrow
streets, avenues and squares; shores with and without structures; garages and lots of every
size. Each builder draws one layout per area from its own list. It is built from the blocks of
:mod:`.scenes` and none of :mod:`.heldout`'s code or numbers: the held-out world stays a world
apart, though both now follow the same written definitions.
"""

from __future__ import annotations

import numpy as np

from .meshes import MeshParts, instances, quad
from .scenes import (
    FAR,
    LENGTH,
    Area,
    M,
    _log_uniform,
    _row,
    _scatter,
    borrow,
    buildings,
    bushes,
    cars,
    ground,
    lane_marks,
    people,
    poles,
    traffic,
    trees,
    wall_line,
)

VERSION = 1  # bump when a layout changes: caches with variety rebuild


def _layout(rng, names: tuple[str, ...]) -> str:
    return names[int(rng.integers(len(names)))]


def _blobs(p: MeshParts, rng, x, y, radius, height, material):
    """Low mounds (dunes, rocks, hedges' crowns): blobs sitting on the ground."""
    r = rng.uniform(*radius, len(x))
    v, f = instances("blob", np.column_stack([x, y, np.zeros(len(x))]),
                     np.column_stack([r, r * rng.uniform(0.6, 1.4, len(x)), rng.uniform(*height, len(x))]))
    p.add(v, f, M[material])


def _spruces(p: MeshParts, rng, x, y, height=(9.0, 20.0)):
    """Conifers: a thin trunk under two or three stacked crowns, narrowing upwards."""
    n = len(x)
    h = rng.uniform(*height, n)
    v, f = instances("cylinder", np.column_stack([x, y, np.zeros(n)]),
                     np.column_stack([np.full(n, 0.18), np.full(n, 0.18), h]))
    p.add(v, f, M["bark"])
    base = rng.uniform(0.25, 0.5, n) * h  # where the crown starts
    for k, share in enumerate((0.0, 0.35, 0.65)):
        z = base + share * (h - base)
        r = rng.uniform(1.2, 2.6, n) * (1.0 - 0.3 * k)
        v, f = instances("blob", np.column_stack([x, y, z + r]), np.column_stack([r, r, 1.3 * r]))
        p.add(v, f, M["leaves"])


def coast(rng) -> Area:
    p = MeshParts()
    layout = _layout(rng, ("promenade", "quay", "cliff", "dunes"))
    road = rng.uniform(3.0, 4.5)
    p.add(*quad(-FAR, LENGTH + FAR, -road, road, 0.0), M["asphalt"])
    p.add(*quad(-FAR, LENGTH + FAR, road, FAR, 0.0), M["grass"])
    lane_marks(p, rng)
    if layout == "promenade":  # a paved walk along the water, shops across the road
        walk = rng.uniform(4.0, 14.0)
        p.add(*quad(-FAR, LENGTH + FAR, -road - walk, -road, 0.0), M["concrete"])
        wall_line(p, rng, -road - walk, rng.uniform(0.9, 1.2), "metal", 0.06, gaps=0.05, seg=(10, 30))
        lx = _row(rng, 0, LENGTH, rng.uniform(18, 35), 2)
        poles(p, rng, lx, np.full(len(lx), -road - walk + 0.8), height=(4, 7), sign=0.0)
        n = rng.poisson(LENGTH / rng.uniform(5, 25))
        people(p, rng, rng.uniform(0, LENGTH, n), -road - rng.uniform(0.5, walk, n))
        buildings(p, rng, (road + rng.uniform(2, 6), road + 12), (8, 14), (4, 14), (6, 20), (0, 8), +1,
                  glass=0.3)
    elif layout == "quay":  # a harbour: containers, sheds and boats at the water's edge
        quay = rng.uniform(8.0, 40.0)
        p.add(*quad(-FAR, LENGTH + FAR, -road - quay, -road, 0.0), M["concrete"])
        n = rng.poisson(LENGTH / rng.uniform(6, 20))
        x, y = rng.uniform(0, LENGTH, n), -road - rng.uniform(3.0, max(quay - 2.0, 3.5), n)
        v, f = instances("box", np.column_stack([x, y, np.zeros(n)]),
                         np.column_stack([rng.choice([6.0, 12.0], n), np.full(n, 2.4),
                                          2.6 * rng.integers(1, 4, n)]), rng.choice([0.0, np.pi / 2], n))
        p.add(v, f, M["metal"])
        n = rng.poisson(LENGTH / rng.uniform(15, 40))  # moored boats beyond the edge
        x, y = rng.uniform(0, LENGTH, n), -road - quay - rng.uniform(2.0, 8.0, n)
        ln = rng.uniform(6.0, 25.0, n)
        v, f = instances("box", np.column_stack([x, y, np.full(n, -0.5)]),
                         np.column_stack([ln, ln * 0.3, rng.uniform(1.5, 3.0, n)]))
        p.add(v, f, M["metal"])
        v, f = instances("box", np.column_stack([x, y, np.full(n, 1.0)]),
                         np.column_stack([ln * 0.35, ln * 0.2, rng.uniform(1.5, 4.0, n)]))
        p.add(v, f, M["glass"])
        bx = _row(rng, 0, LENGTH, rng.uniform(15, 40), 3)
        poles(p, rng, bx, np.full(len(bx), -road - quay + 0.5), height=(0.6, 0.9), sign=0.0)
        if rng.random() < 0.7:
            buildings(p, rng, (road + 5, road + 25), (15, 40), (6, 14), (20, 60), (5, 40), +1,
                      material="metal")
    elif layout == "cliff":  # a rock face inland, the sea just beyond the rail
        face = road + rng.uniform(1.5, 8.0)
        wall_line(p, rng, face + 7.5, rng.uniform(8.0, 40.0), "concrete", 15.0, seg=(5, 30))
        _blobs(p, rng, *_scatter(rng, 0.02, 0, LENGTH, road + 0.5, face, both=False), (0.4, 1.5),
               (0.4, 1.2), "concrete")
        p.add(*quad(-FAR, LENGTH + FAR, -road - 1.5, -road, 0.0), M["grass"])
        wall_line(p, rng, -road - 0.8, 0.35, "metal", 0.1, gaps=0.05, z0=0.45)
    else:  # dunes: sand on both sides, grass and scrub inland, the sea farther off
        shore = road + rng.uniform(15.0, 60.0)
        p.add(*quad(-FAR, LENGTH + FAR, -shore, -road, 0.0), M["sand"])
        x, y = _scatter(rng, rng.uniform(0.005, 0.03), 0, LENGTH, road + 3, shore, both=False)
        _blobs(p, rng, x, -y, (2.0, 8.0), (0.8, 4.0), "sand")
        _blobs(p, rng, *_scatter(rng, rng.uniform(0.01, 0.05), 0, LENGTH, road + 2, 60), (0.4, 1.5),
               (0.4, 1.2), "leaves")
    n = rng.poisson(LENGTH / rng.uniform(30, 90))
    cars(p, rng, rng.uniform(0, LENGTH, n), rng.choice([-1.7, 1.7], n))
    traffic(p, rng, road, rng.uniform(0.0, 0.03))
    return Area(p, (40.0, LENGTH - 40.0), 1.0)


def forest(rng) -> Area:
    p = MeshParts()
    layout = _layout(rng, ("clearing", "track", "conifers", "cut bank"))
    road = rng.uniform(1.5, 2.5) if layout == "track" else rng.uniform(2.5, 3.5)
    ground(p, road, "grass", road="sand" if layout == "track" else "asphalt")
    near = 0.5 if layout == "track" else rng.uniform(1.0, 4.0)
    x, y = _scatter(rng, rng.uniform(0.01, 0.15), -30, LENGTH + 30, road + near, 60.0)
    if layout == "clearing":  # stretches with no trees on one side or both
        centres = rng.uniform(0, LENGTH, rng.integers(1, 4))
        half = rng.uniform(15.0, 50.0, len(centres))
        both = rng.random() < 0.5
        open_ = np.any(np.abs(x[:, None] - centres) < half, axis=1) & ((y > 0) | both)
        x, y = x[~open_], y[~open_]
    if layout == "conifers":
        _spruces(p, rng, x, y)
    else:
        trees(p, rng, x, y, trunk=(2.0, 10.0), crown=(1.5, 5.0))
    if layout == "cut bank":  # the road cut into a slope: an earth bank on one side
        side = rng.choice([-1.0, 1.0])
        wall_line(p, rng, side * (road + rng.uniform(1.2, 3.0)), rng.uniform(1.5, 6.0), "grass", 2.0,
                  seg=(20, 80))
    bushes(p, rng, *_scatter(rng, rng.uniform(0.01, 0.1), -30, LENGTH + 30, road + 0.5, 40.0))
    borrow(p, rng, "forest", road + 6.0)
    if layout != "track":
        lane_marks(p, rng)
        n = rng.poisson(LENGTH / rng.uniform(40, 150))
        cars(p, rng, rng.uniform(0, LENGTH, n), rng.choice([-1.5, 1.5], n))
        traffic(p, rng, road, rng.uniform(0.0, 0.02))
    return Area(p, (40.0, LENGTH - 40.0), 0.5 if layout == "track" else 0.8)


def parking_in(rng) -> Area:
    p = MeshParts()
    layout = _layout(rng, ("hall", "deck", "small garage"))
    if layout == "small garage":
        length, half_w, height = rng.uniform(12.0, 30.0), rng.uniform(6.0, 9.0), rng.uniform(2.1, 2.6)
    else:
        length, half_w = _log_uniform(rng, 30.0, 140.0), _log_uniform(rng, 8.0, 30.0)
        height = rng.uniform(2.3, 3.0)
    p.add(*quad(-FAR, LENGTH + FAR, -FAR, FAR, 0.0), M["slab"])
    p.add(*quad(-3, length + 3, -half_w - 1, half_w + 1, height), M["slab"])
    for y in (-half_w, half_w):
        if layout == "deck":  # open on both sides above a parapet, the city around
            wall_line(p, rng, y, rng.uniform(0.9, 1.3), "concrete", 0.25, x0=-3, x1=length + 3)
            buildings(p, rng, (half_w + 8, half_w + 50), (10, 20), (5, 30), (10, 30), (3, 20),
                      int(np.sign(y)), glass=0.3)
        else:
            wall_line(p, rng, y, height, "wall" if rng.random() < 0.5 else "concrete", 0.3,
                      x0=-3, x1=length + 3)
    for x in (-3.0, length + 3.0):
        v, f = instances("box", np.array([[x, 0, 0]]), np.array([[0.3, 2 * half_w + 2, height]]))
        p.add(v, f, M["concrete"])
    if layout != "small garage":  # round pillars on a grid
        spacing = rng.uniform(7.0, 9.0)
        gx, gy = np.meshgrid(np.arange(spacing / 2, length, spacing),
                             np.arange(-half_w + spacing / 2, half_w - 1, spacing))
        r = rng.uniform(0.25, 0.5)
        aisle = np.abs(gy.ravel()) > 3.0  # the drive's aisle stays clear
        v, f = instances("cylinder", np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])[aisle],
                         (r, r, height))
        p.add(v, f, M["concrete"])
    if layout == "hall" and rng.random() < 0.6:  # a ramp down at one end
        v, f = instances("box", np.array([[length * rng.uniform(0.2, 0.8), half_w - 3.5, 0.0]]),
                         np.array([[20.0, 6.0, 1.2]]))
        p.add(v, f, M["concrete"])
    occupancy = rng.uniform(0.0, 1.0)  # from empty at night to full
    bx = np.arange(1.5, length - 1.5, 2.5)
    rows = [half_w - 2.4, -half_w + 2.4] + ([] if layout == "small garage" else
                                            [y for y in np.arange(-half_w + 8.0, half_w - 5.0, 6.0)
                                             if abs(y) > 3.8])
    cx, cy = np.meshgrid(bx, rows)
    sel = rng.random(cx.size) < occupancy
    cars(p, rng, cx.ravel()[sel], cy.ravel()[sel], yaw=np.pi / 2)
    n = rng.poisson(length / 30)
    people(p, rng, rng.uniform(0, length, n), rng.choice([-1, 1], n) * rng.uniform(1.8, 3.0, n))
    return Area(p, (min(6.0, length / 3), max(length - 6.0, length * 2 / 3)), 0.6)


def parking_out(rng) -> Area:
    p = MeshParts()
    layout = _layout(rng, ("between buildings", "islands", "street bays", "store"))
    half_w = {"between buildings": rng.uniform(6.0, 15.0), "islands": rng.uniform(25.0, 70.0),
              "street bays": rng.uniform(7.0, 10.0), "store": rng.uniform(15.0, 45.0)}[layout]
    ground(p, half_w, "concrete" if layout == "street bays" else "grass", road="asphalt")
    occupancy = rng.uniform(0.1, 1.0)
    if layout == "street bays":  # angled bays along both kerbs of a street, shops behind
        bx = np.arange(0, LENGTH, 2.8)
        for side in (-1, 1):
            sel = rng.random(len(bx)) < occupancy
            cars(p, rng, bx[sel], np.full(sel.sum(), side * (half_w - 2.5)),
                 yaw=side * rng.uniform(0.7, 1.2))
        buildings(p, rng, (half_w + 3, half_w + 6), (10, 15), (4, 10), (8, 25), (0, 10), +1, glass=0.4)
        if rng.random() < 0.6:
            buildings(p, rng, (half_w + 3, half_w + 6), (10, 15), (4, 10), (8, 25), (0, 10), -1, glass=0.4)
    else:
        rows = np.arange(4.5, half_w - 2.5, rng.uniform(5.5, 6.5))
        rows = np.concatenate([rows, -rows])
        bx = np.arange(0, LENGTH, 2.6)
        cx, cy = np.meshgrid(bx, rows)
        sel = rng.random(cx.size) < occupancy
        cars(p, rng, cx.ravel()[sel], cy.ravel()[sel], yaw=np.pi / 2)
        if layout == "islands":  # planted islands with trees and lamps between pairs of rows
            for y in rows[: len(rows) // 2][1::2]:
                for side in (-1, 1):
                    ix = _row(rng, 0, LENGTH, rng.uniform(10, 25), 2)
                    trees(p, rng, ix, np.full(len(ix), side * (y + 3.0)), trunk=(2, 5), crown=(1, 2.5))
                    poles(p, rng, ix[::3] + 4.0, np.full(len(ix[::3]), side * (y + 3.0)),
                          height=(8, 12), sign=0.05)
        if layout == "between buildings":  # walls of buildings at the lot's edge
            for side in (-1, 1):
                buildings(p, rng, (half_w + 0.5, half_w + 3), (10, 25), (6, 20), (10, 40), (0, 6), side,
                          glass=0.2)
        if layout == "store":  # a long low store on one side, trolley shelters in the lot
            side = rng.choice([-1, 1])
            buildings(p, rng, (half_w + 2, half_w + 8), (30, 60), (5, 9), (40, 120), (10, 40), side,
                      material="metal")
            sx = _row(rng, 0, LENGTH, rng.uniform(30, 60), 5)
            v, f = instances("box", np.column_stack([sx, np.full(len(sx), -side * half_w * 0.4),
                                                    np.zeros(len(sx))]), (6.0, 1.5, 2.2))
            p.add(v, f, M["metal"])
    n = rng.poisson(LENGTH / 35)
    people(p, rng, rng.uniform(0, LENGTH, n), rng.uniform(-half_w, half_w, n))
    borrow(p, rng, "parking_out", half_w + 2.0)
    traffic(p, rng, 3.0, rng.uniform(0.0, 0.04))
    return Area(p, (40.0, LENGTH - 40.0), 1.0)


def residential(rng) -> Area:
    p = MeshParts()
    layout = _layout(rng, ("front gardens", "lane", "flats", "detached"))
    road = rng.uniform(1.8, 2.8) if layout == "lane" else rng.uniform(2.5, 5.0)
    ground(p, road, "grass", road="asphalt")
    for side in (-1, 1):
        if layout == "lane":  # walls at the road's edge, houses right behind them
            wall_line(p, rng, side * (road + 0.2), rng.uniform(1.4, 2.5), "wall", 0.2, gaps=0.1, seg=(5, 15))
            buildings(p, rng, (road + 1.0, road + 3.0), (6, 10), (4.5, 7.5), (6, 11), (0.5, 3.0), side,
                      roofs=True)
        elif layout == "flats":  # blocks of three to five storeys behind lawns and parking bays
            front = road + rng.uniform(6.0, 18.0)
            buildings(p, rng, (front, front + 4), (10, 14), (9.0, 16.0), (15, 40), (6, 20), side)
            bx = np.arange(0, LENGTH, 2.6)
            sel = rng.random(len(bx)) < rng.uniform(0.2, 0.8)
            cars(p, rng, bx[sel], np.full(sel.sum(), side * (road + 3.0)), yaw=np.pi / 2)
        else:  # houses behind gardens: hedges or fences at the front, a car in some driveways
            front = road + (rng.uniform(5.0, 14.0) if layout == "front gardens" else rng.uniform(3.0, 8.0))
            gap = (1.0, 4.0) if layout == "front gardens" else (4.0, 15.0)
            buildings(p, rng, (front, front + 3.0), (7, 12), (3.0, 9.0), (7, 14), gap, side, roofs=True)
            if rng.random() < 0.7:
                hedge = rng.random() < 0.5
                wall_line(p, rng, side * (road + 1.0), rng.uniform(0.8, 2.0), "leaves" if hedge else "fence",
                          0.6 if hedge else 0.05, gaps=0.2, seg=(6, 18))
            dx = _row(rng, 0, LENGTH, rng.uniform(10, 20), 2, rng.uniform(0.2, 0.7))
            cars(p, rng, dx, np.full(len(dx), side * (road + 3.5)), yaw=np.pi / 2)
            x, y = _scatter(rng, rng.uniform(0.005, 0.03), 0, LENGTH, road + 2.0, front, both=False)
            trees(p, rng, x, side * y, trunk=(1.5, 5.0), crown=(1.0, 3.0))
    px = _row(rng, 0, LENGTH, rng.uniform(25, 50), 3)
    poles(p, rng, px, np.full(len(px), road + 0.4), height=(6, 11), sign=0.2)
    n = 0 if layout == "lane" else rng.poisson(LENGTH / rng.uniform(25, 80))  # parked at the kerb
    cars(p, rng, rng.uniform(0, LENGTH, n), rng.choice([-1, 1], n) * (road - 0.9))
    n = rng.poisson(LENGTH / 60)
    people(p, rng, rng.uniform(0, LENGTH, n), rng.choice([-1, 1], n) * (road + 0.4))
    borrow(p, rng, "residential", road + 14.0)
    traffic(p, rng, road, rng.uniform(0.0, 0.02))
    return Area(p, (40.0, LENGTH - 40.0), 0.5 if layout == "lane" else 0.7)


def urban(rng) -> Area:
    p = MeshParts()
    layout = _layout(rng, ("canyon", "median", "square", "arcade"))
    road = rng.uniform(3.0, 5.0) if layout == "canyon" else rng.uniform(5.0, 10.0)
    walk = rng.uniform(1.5, 3.5) if layout == "canyon" else rng.uniform(3.0, 8.0)
    ground(p, road, "concrete", road="asphalt")
    lane_marks(p, rng, road / 2)
    lane_marks(p, rng, -road / 2)
    far = road  # the +y side's kerb; past a median the other carriageway
    if layout == "median":  # the drive in one carriageway, a planted median, the other beyond
        median = rng.uniform(3.0, 8.0)
        far = 2 * road + median
        p.add(*quad(-FAR, LENGTH + FAR, road, road + median, 0.05), M["grass"])
        p.add(*quad(-FAR, LENGTH + FAR, road + median, far, 0.02), M["asphalt"])
        mx = _row(rng, 0, LENGTH, rng.uniform(7, 15), 1.5)
        trees(p, rng, mx, road + median / 2 + rng.uniform(-median / 4, median / 4, len(mx)),
              trunk=(3, 7), crown=(1.5, 4))
        n = rng.poisson(LENGTH / rng.uniform(8, 20))
        cars(p, rng, rng.uniform(0, LENGTH, n), road + median + rng.uniform(1, road - 1, n))
    edges = {-1: road + walk, 1: far + walk}  # where the facades stand
    low, high = sorted(rng.uniform(12.0 if layout == "canyon" else 6.0, 70.0, 2))
    square = (0.0, 0.0)
    if layout == "square":  # one side opens onto a plaza, its far side a wall of facades
        c, w = rng.uniform(80, LENGTH - 80), rng.uniform(40.0, 140.0)
        square, depth, edge = (c - w / 2, c + w / 2), rng.uniform(25.0, 70.0), edges[1]
        buildings(p, rng, (edge + depth, edge + depth + 2), (15, 30), (low, high + 5), (10, 40), (0, 3),
                  +1, glass=0.4, material="concrete", x0=square[0], x1=square[1])
        n = rng.poisson(w * depth / rng.uniform(30, 150))
        people(p, rng, rng.uniform(*square, n), edge + rng.uniform(0, depth, n))
        lx = rng.uniform(*square, rng.integers(2, 10))
        poles(p, rng, lx, edge + rng.uniform(2, depth - 2, len(lx)), height=(4, 8), sign=0.0)
        if rng.random() < 0.6:
            tx = rng.uniform(*square, rng.integers(2, 12))
            trees(p, rng, tx, edge + rng.uniform(3, depth - 3, len(tx)), trunk=(2.5, 6), crown=(1.5, 3.5))
    glass = rng.uniform(0.2, 0.7)
    for side, edge in edges.items():
        buildings(p, rng, (edge, edge + 1.0), (15, 30), (low, high + 5), (10, 40), (0.0, 2.0), side,
                  glass=glass, material="concrete", exclude=[square] if side == 1 else ())
        if layout == "arcade":  # a colonnade along the walk under the first floor
            z = rng.uniform(3.5, 6.0)
            ax = np.arange(0, LENGTH, rng.uniform(4.0, 7.0))
            v, f = instances("box", np.column_stack([ax, np.full(len(ax), side * (edge - walk + 0.5)),
                                                    np.zeros(len(ax))]), (0.6, 0.6, z))
            p.add(v, f, M["concrete"])
            v, f = instances("box", np.array([[LENGTH / 2, side * (edge - walk / 2), z]]),
                             np.array([[LENGTH + 120, walk, 0.6]]))
            p.add(v, f, M["concrete"])
        px = _row(rng, 0, LENGTH, rng.uniform(15, 30), 2)
        poles(p, rng, px, np.full(len(px), side * (edge - walk + 0.5)), height=(6, 10), sign=0.5)
        n = rng.poisson(LENGTH / rng.uniform(2, 10))
        people(p, rng, rng.uniform(0, LENGTH, n), side * rng.uniform(edge - walk + 0.3, edge - 0.3, n))
    n = rng.poisson(LENGTH / rng.uniform(5, 15))
    cars(p, rng, rng.uniform(0, LENGTH, n), rng.uniform(-road + 1, road - 1, n))
    traffic(p, rng, road, rng.uniform(0.03, 0.1))
    return Area(p, (40.0, LENGTH - 40.0), road * 0.6)


BUILDERS = {"coast": coast, "forest": forest, "parking_in": parking_in,
            "parking_out": parking_out, "residential": residential, "urban": urban}
