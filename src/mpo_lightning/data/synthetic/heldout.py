"""The held-out world: a second family of areas for the six categories, written apart from
:mod:`.scenes` (its own layouts, elements and parameter ranges; only the mesh primitives and the
simulator's material table are shared), never trained on. Methods are chosen on it, beside the
shared real scans; see docs/simulator.md, "The held-out world".

What each category is, as the Sparse MPO shows it (the paper's Fig. 1 and its text), and what
this world varies within it:

- coast: a road beside the sea, which returns nothing; an open shore, a promenade, a harbour
  quay or a cliff road; few structures, most on the landward side.
- forest: a road through woods; dense or sparse stands, conifers or broadleaves, forest roads
  with a bank on one side, clearings.
- parking_in: a car park under a ceiling; underground halls, decks with open sides behind a
  parapet, small garages; pillars in a grid, parked cars.
- parking_out: an open-air lot; small lots between buildings, big lots with aisles and light
  poles, lots along a street; parked cars at any occupancy.
- residential: houses of one to three storeys; narrow lanes between walls and hedges,
  suburban streets with front gardens and driveways, blocks of flats.
- urban: the city centre; street canyons, avenues with a planted median, squares, arcades;
  tall buildings, traffic and people.
"""

from __future__ import annotations

import numpy as np

from .meshes import MeshParts, instances, quad
from .scenes import Area, M

SPAN = 260.0  # metres of drive per area
EDGE = 140.0  # the ground reaches this far beyond the drive


def _ground(p: MeshParts, y0: float, y1: float, material: str, z: float = 0.0) -> None:
    p.add(*quad(-EDGE, SPAN + EDGE, y0, y1, z), M[material])


def _poisson_xy(rng, per_m2: float, y0: float, y1: float, sides=(-1, 1)):
    """Points at ``per_m2`` in the bands y0 < |y| < y1 on the given sides, over the drive."""
    xs, ys = [], []
    for side in sides:
        n = rng.poisson(per_m2 * (SPAN + 2 * 40) * (y1 - y0))
        xs.append(rng.uniform(-40, SPAN + 40, n))
        ys.append(side * rng.uniform(y0, y1, n))
    return np.concatenate(xs), np.concatenate(ys)


def _conifers(p: MeshParts, rng, x, y, height=(8.0, 22.0)) -> None:
    """A trunk and a crown of three stacked, narrowing blobs (a cone seen by a scanner)."""
    n = len(x)
    h = rng.uniform(*height, n)
    r = 0.08 + 0.012 * h
    p.add(*instances("cylinder", np.column_stack([x, y, np.zeros(n)]), np.column_stack([r, r, h])),
          M["bark"])
    base = h * rng.uniform(0.25, 0.45, n)
    width = h * rng.uniform(0.12, 0.2, n)
    for k, shrink in enumerate((1.0, 0.7, 0.4)):
        z = base + (h - base) * (0.2 + 0.3 * k)
        p.add(*instances("blob", np.column_stack([x, y, z]),
                         np.column_stack([width * shrink, width * shrink, (h - base) * 0.25])),
              M["leaves"])


def _broadleaves(p: MeshParts, rng, x, y, height=(4.0, 12.0)) -> None:
    """A trunk and a crown of two to four overlapping blobs."""
    n = len(x)
    h = rng.uniform(*height, n)
    r = rng.uniform(0.1, 0.3, n)
    p.add(*instances("cylinder", np.column_stack([x, y, np.zeros(n)]), np.column_stack([r, r, h])),
          M["bark"])
    for _ in range(int(rng.integers(2, 5))):
        c = h * rng.uniform(0.18, 0.35, n)
        off = rng.normal(0, 0.35, (n, 2)) * c[:, None]
        p.add(*instances("blob", np.column_stack([x + off[:, 0], y + off[:, 1], h - 0.3 * c]),
                         np.column_stack([c, c, 0.8 * c])), M["leaves"])


def _undergrowth(p: MeshParts, rng, x, y) -> None:
    r = rng.uniform(0.25, 0.9, len(x))
    p.add(*instances("blob", np.column_stack([x, y, 0.2 * r]), np.column_stack([1.4 * r, r, 0.7 * r]),
                     rng.uniform(0, np.pi, len(x))), M["leaves"])


def _vehicles(p: MeshParts, rng, x, y, yaw) -> None:
    """Cars, vans and small kei cars: a body and a cabin; the plates retro-reflective."""
    n = len(x)
    yaw = np.broadcast_to(np.asarray(yaw, float), (n,))
    kind = rng.choice(3, n, p=[0.6, 0.15, 0.25])  # car, van, kei
    length = np.choose(kind, [rng.uniform(4.2, 4.9, n), rng.uniform(4.6, 5.4, n), rng.uniform(3.3, 3.5, n)])
    width = np.choose(kind, [rng.uniform(1.7, 1.85, n), rng.uniform(1.8, 1.95, n), np.full(n, 1.47)])
    body = np.choose(kind, [rng.uniform(0.6, 0.8, n), rng.uniform(1.3, 1.6, n), rng.uniform(0.8, 1.0, n)])
    cabin = np.choose(kind, [rng.uniform(0.5, 0.65, n), rng.uniform(0.4, 0.5, n), rng.uniform(0.6, 0.75, n)])
    clearance = 0.2
    p.add(*instances("box", np.column_stack([x, y, np.full(n, clearance)]),
                     np.column_stack([length, width, body]), yaw), M["car"])
    p.add(*instances("box", np.column_stack([x, y, clearance + body]),
                     np.column_stack([length * rng.uniform(0.45, 0.7, n), width * 0.9, cabin]), yaw),
          M["glass"])
    c, s = np.cos(yaw), np.sin(yaw)
    ends = np.concatenate([np.column_stack([x + sign * 0.5 * length * c, y + sign * 0.5 * length * s,
                                            np.full(n, clearance + 0.15)]) for sign in (-1, 1)])
    p.add(*instances("box", ends, (0.04, 0.4, 0.12), np.concatenate([yaw, yaw])), M["retro"])


def _parked_rows(p: MeshParts, rng, x0, x1, y, occupancy, yaw, pitch=2.5) -> None:
    """Bays every ``pitch`` metres along x at lateral ``y``, each taken with ``occupancy``."""
    x = np.arange(x0, x1, pitch)
    taken = rng.random(len(x)) < occupancy
    n = int(taken.sum())
    _vehicles(p, rng, x[taken], np.full(n, y) + rng.normal(0, 0.15, n), yaw + rng.normal(0, 0.04, n))


def _blocks(p: MeshParts, rng, x0, x1, side, front, depth, height, width, gap, material="wall",
            glass=0.0) -> None:
    """Buildings whose fronts stand ``front`` metres from the drive on ``side``."""
    x = x0
    while x < x1:
        w = rng.uniform(*width)
        d, h, f = rng.uniform(*depth), rng.uniform(*height), rng.uniform(*front)
        mat = "glass" if rng.random() < glass else material
        p.add(*instances("box", np.array([[x + w / 2, side * (f + d / 2), 0.0]]), np.array([[w, d, h]])),
              M[mat])
        x += w + rng.uniform(*gap)


def _houses(p: MeshParts, rng, x0, x1, side, front, storeys=(1, 3)) -> None:
    """Detached houses with gable roofs, some with a car in the drive."""
    x = x0
    while x < x1:
        w, d = rng.uniform(7, 12), rng.uniform(7, 11)
        h = 2.8 * rng.integers(storeys[0], storeys[1] + 1) + 0.4
        f = rng.uniform(*front)
        yc = side * (f + d / 2)
        p.add(*instances("box", np.array([[x + w / 2, yc, 0.0]]), np.array([[w, d, h]])), M["wall"])
        p.add(*instances("prism", np.array([[x + w / 2, yc, h]]),
                         np.array([[w + 0.8, d + 0.8, rng.uniform(1.2, 2.8)]])), M["roof"])
        if f > 5.5 and rng.random() < 0.5:
            _vehicles(p, rng, np.array([x + rng.uniform(2.5, w - 2.5)]), np.array([side * (f - 2.5)]),
                      0.0)
        x += w + rng.uniform(1.0, 6.0)


def _wall(p: MeshParts, rng, x0, x1, y, height, material="wall", thickness=0.2, gap=0.0, z0=0.0) -> None:
    """A wall, hedge or railing along x at ``y``, in pieces with openings where ``gap`` > 0."""
    x, centers, sizes = x0, [], []
    while x < x1:
        piece = rng.uniform(4.0, 25.0)
        centers.append((x + piece / 2, y, z0))
        sizes.append((piece, thickness, height))
        x += piece + (rng.uniform(1.0, 6.0) if rng.random() < gap else 0.0)
    p.add(*instances("box", np.array(centers), np.array(sizes)), M[material])


def _lamps(p: MeshParts, rng, x0, x1, y, spacing, height=(5.0, 9.0)) -> None:
    x = np.arange(x0, x1, spacing) + rng.uniform(0, spacing)
    n = len(x)
    h = rng.uniform(*height)
    p.add(*instances("cylinder", np.column_stack([x, np.full(n, y), np.zeros(n)]), (0.1, 0.1, h)),
          M["metal"])
    p.add(*instances("box", np.column_stack([x, np.full(n, y - 0.6 * np.sign(y)), np.full(n, h)]),
                     (0.5, 1.4, 0.2)), M["metal"])


def _pedestrians(p: MeshParts, rng, n, y0, y1) -> None:
    x, y = rng.uniform(0, SPAN, n), rng.choice([-1, 1], n) * rng.uniform(y0, y1, n)
    p.add(*instances("cylinder", np.column_stack([x, y, np.zeros(n)]),
                     np.column_stack([np.full(n, 0.22), np.full(n, 0.22), rng.uniform(1.5, 1.85, n)])),
          M["person"])


def _clear(lane: float) -> float:
    """How far from the road's centre the scanning vehicle comes (the simulator's pose: within
    ``lane`` of a line ``min(lane, 1.5)`` off the centre), plus a car's half-width."""
    return lane + min(lane, 1.5) + 1.5


def _traffic(p: MeshParts, rng, half_width, per_100m, lane) -> None:
    """Vehicles on the road, clear of the scanning vehicle's own path."""
    y0, y1 = _clear(lane), half_width - 1.0
    if y1 <= y0:
        return
    n = rng.poisson(per_100m * SPAN / 100)
    x = rng.uniform(0, SPAN, n)
    y = rng.choice([-1, 1], n) * rng.uniform(y0, y1, n)
    _vehicles(p, rng, x, y, np.where(y > 0, np.pi, 0.0) + rng.normal(0, 0.03, n))


def coast(rng) -> Area:
    p = MeshParts()
    variant = rng.choice(["open shore", "promenade", "harbour", "cliff road"])
    half = rng.uniform(3.0, 5.0)
    sea = -half - (rng.uniform(0.5, 3.0) if variant == "cliff road" else rng.uniform(3.0, 30.0))
    _ground(p, -half, half, "asphalt")
    _ground(p, half, EDGE, "grass" if variant in ("open shore", "cliff road") else "concrete")
    _ground(p, sea, -half, "sand" if variant == "open shore" else "concrete")  # beyond: water
    if variant == "open shore":
        n = rng.poisson(SPAN / 12)  # dunes and driftwood on the beach
        p.add(*instances("blob", np.column_stack([rng.uniform(0, SPAN, n), rng.uniform(sea, -half - 1, n),
                                                  np.zeros(n)]),
                         np.column_stack([rng.uniform(2, 6, n), rng.uniform(1, 3, n),
                                          rng.uniform(0.3, 1.2, n)])),
              M["sand"])
        x, y = _poisson_xy(rng, rng.uniform(0.0, 0.01), half + 3, 60, sides=(1,))
        _broadleaves(p, rng, x, y, (3.0, 7.0))
    elif variant == "promenade":
        _wall(p, rng, 0, SPAN, sea + 0.2, 1.0, "metal", 0.08, gap=0.1)
        _lamps(p, rng, 0, SPAN, -half - 1.0, rng.uniform(18, 35))
        _blocks(p, rng, -40, SPAN + 40, +1, (half + 4, half + 12), (8, 14), (5, 14), (8, 20), (2, 15))
        _pedestrians(p, rng, rng.poisson(15), half + 0.5, half + 3)
    elif variant == "harbour":
        n = rng.poisson(SPAN / 6)  # containers and sheds on the quay
        p.add(*instances("box", np.column_stack([rng.uniform(0, SPAN, n), rng.uniform(half + 6, 50, n),
                                                 np.zeros(n)]),
                         np.column_stack([rng.choice([6.1, 12.2], n), np.full(n, 2.44),
                                          2.6 * rng.integers(1, 4, n)]), rng.choice([0, np.pi / 2], n)),
              M["metal"])
        x = np.arange(0, SPAN, rng.uniform(10, 25))
        p.add(*instances("cylinder", np.column_stack([x, np.full(len(x), sea + 0.4), np.zeros(len(x))]),
                         (0.2, 0.2, 0.6)), M["metal"])  # bollards
        n = rng.poisson(SPAN / 40)  # boats beside the quay
        p.add(*instances("box", np.column_stack([rng.uniform(0, SPAN, n), np.full(n, sea - 3.0),
                                                 np.full(n, -0.5)]),
                         np.column_stack([rng.uniform(6, 15, n), rng.uniform(2.5, 4.0, n),
                                          rng.uniform(1.5, 4.0, n)])),
              M["metal"])
    else:
        _wall(p, rng, -40, SPAN + 40, half + rng.uniform(0.5, 2.0), rng.uniform(8, 30), "concrete", 3.0)
        _wall(p, rng, 0, SPAN, -half - 0.4, 0.35, "metal", 0.1, gap=0.05, z0=0.45)
        x, y = _poisson_xy(rng, 0.01, half + 3, 40, sides=(1,))
        _conifers(p, rng, x, y, (6.0, 14.0))
    _traffic(p, rng, half, rng.uniform(0.0, 2.0), 0.7)
    return Area(p, (30.0, SPAN - 30.0), 0.7)


def forest(rng) -> Area:
    p = MeshParts()
    variant = rng.choice(["dense stand", "sparse stand", "forest road", "clearing"])
    half = rng.uniform(2.0, 3.5)
    _ground(p, -half, half, "asphalt" if variant != "forest road" else "concrete")
    _ground(p, half, EDGE, "grass")
    _ground(p, -EDGE, -half, "grass")
    density = {"dense stand": (0.08, 0.2), "sparse stand": (0.008, 0.03),
               "forest road": (0.04, 0.12), "clearing": (0.05, 0.15)}[variant]
    x, y = _poisson_xy(rng, rng.uniform(*density), half + 0.8, 70)
    if variant == "clearing":  # an open stretch of the drive, trees all round it
        centre, radius = rng.uniform(60, SPAN - 60), rng.uniform(15, 45)
        keep = np.hypot(x - centre, y) > radius
        x, y = x[keep], y[keep]
    conifer = rng.random(len(x)) < rng.uniform(0.0, 1.0)
    _conifers(p, rng, x[conifer], y[conifer])
    _broadleaves(p, rng, x[~conifer], y[~conifer])
    _undergrowth(p, rng, *_poisson_xy(rng, rng.uniform(0.02, 0.15), half + 0.3, 30))
    if variant == "forest road":  # a cut bank on one side
        side = rng.choice([-1, 1])
        _wall(p, rng, -40, SPAN + 40, side * (half + rng.uniform(0.5, 2.5)), rng.uniform(1.5, 6.0),
              "grass", 1.5)
    _traffic(p, rng, half, rng.uniform(0.0, 0.6), 0.6)
    return Area(p, (30.0, SPAN - 30.0), 0.6)


def parking_in(rng) -> Area:
    p = MeshParts()
    variant = rng.choice(["underground", "deck", "small garage"])
    height = {"underground": (2.3, 2.9), "deck": (2.6, 3.3), "small garage": (2.2, 2.6)}[variant]
    ceiling = rng.uniform(*height)
    width = rng.uniform(10, 16) if variant == "small garage" else rng.uniform(25, 70)
    length = SPAN if variant != "small garage" else rng.uniform(60, 120)
    p.add(*quad(-10, length + 10, -width / 2, width / 2, 0.0), M["concrete"])
    p.add(*quad(-10, length + 10, -width / 2, width / 2, ceiling), M["slab"])
    if variant == "deck":  # open sides: a parapet, then nothing (or the town, far off)
        for side in (-1, 1):
            _wall(p, rng, -10, length + 10, side * width / 2, rng.uniform(0.9, 1.2), "concrete", 0.2)
        if rng.random() < 0.5:
            _blocks(p, rng, -60, length + 60, rng.choice([-1, 1]), (width / 2 + 20, width / 2 + 60),
                    (10, 20), (10, 40), (10, 30), (5, 20))
    else:
        for side in (-1, 1):
            _wall(p, rng, -10, length + 10, side * width / 2, ceiling, "wall", 0.3)
        for end in (-10, length + 10):
            p.add(*instances("box", np.array([[end, 0, 0]]), np.array([[0.3, width, ceiling]])), M["wall"])
    pitch = rng.uniform(7.0, 9.0)  # pillars in a grid
    gx = np.arange(0, length, pitch)
    gy = np.arange(-width / 2 + pitch / 2, width / 2, pitch)
    gx, gy = np.meshgrid(gx, gy[np.abs(gy) > 3.0])
    s = rng.uniform(0.5, 0.9)
    p.add(*instances("box", np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)]), (s, s, ceiling)),
          M["concrete"])
    occupancy = rng.uniform(0.2, 0.95)
    for y in np.arange(-width / 2 + 2.8, width / 2 - 2.0, 6.5):
        if abs(y) > _clear(0.8) + 2.0:  # a bay's car lies across it, ~2.5 m each way
            _parked_rows(p, rng, 2, length - 2, y, occupancy, np.pi / 2)
    n = rng.poisson(length / 25)  # ducts and beams under the ceiling
    p.add(*instances("box", np.column_stack([rng.uniform(0, length, n), np.zeros(n),
                                             np.full(n, ceiling - 0.5)]),
                     np.column_stack([np.full(n, 0.5), np.full(n, width), np.full(n, 0.5)])), M["concrete"])
    return Area(p, (8.0, length - 8.0), 0.8)


def parking_out(rng) -> Area:
    p = MeshParts()
    variant = rng.choice(["small lot", "big lot", "street lot"])
    _ground(p, -EDGE, EDGE, "asphalt")
    occupancy = rng.uniform(0.15, 0.95)
    if variant == "street lot":  # bays along the street, shops behind
        for side in (-1, 1):
            _parked_rows(p, rng, 0, SPAN, side * rng.uniform(5.5, 7.5), occupancy, np.pi / 2)
            _blocks(p, rng, -30, SPAN + 30, side, (10, 20), (8, 15), (4, 10), (10, 30), (2, 20))
    else:
        reach = rng.uniform(18, 35) if variant == "small lot" else rng.uniform(45, 110)
        for y in np.arange(6.0, reach, rng.uniform(14, 17)):  # two facing rows an aisle apart
            for side in (-1, 1):
                for dy in (0.0, 5.2):
                    _parked_rows(p, rng, 0, SPAN, side * (y + dy), occupancy, np.pi / 2)
            if rng.random() < 0.5:  # an island with trees between the rows
                x = np.arange(0, SPAN, rng.uniform(12, 30))
                _broadleaves(p, rng, x, np.full(len(x), rng.choice([-1, 1]) * (y + 2.6)), (3.0, 7.0))
        _lamps(p, rng, 0, SPAN, reach / 2, rng.uniform(25, 50), (8.0, 12.0))
        if variant == "small lot":
            for side in (-1, 1):
                _blocks(p, rng, -30, SPAN + 30, side, (reach + 3, reach + 8), (10, 20), (6, 25),
                        (15, 40), (0, 8))
        else:
            _wall(p, rng, -40, SPAN + 40, rng.choice([-1, 1]) * (reach + 4), 1.8, "fence", 0.05)
    _pedestrians(p, rng, rng.poisson(6), 3, 20)
    return Area(p, (30.0, SPAN - 30.0), 1.0)


def residential(rng) -> Area:
    p = MeshParts()
    variant = rng.choice(["narrow lane", "suburban street", "flats"])
    half = {"narrow lane": (1.8, 2.6), "suburban street": (3.0, 4.5), "flats": (3.0, 5.0)}[variant]
    half = rng.uniform(*half)
    _ground(p, -half, half, "asphalt")
    _ground(p, half, EDGE, "grass" if variant == "suburban street" else "concrete")
    _ground(p, -EDGE, -half, "grass" if variant == "suburban street" else "concrete")
    for side in (-1, 1):
        if variant == "narrow lane":
            _wall(p, rng, -30, SPAN + 30, side * (half + 0.2), rng.uniform(1.2, 2.0),
                  "leaves" if rng.random() < 0.3 else "wall", 0.25, gap=0.3)
            _houses(p, rng, -30, SPAN + 30, side, (half + 1.5, half + 4.0), (1, 2))
        elif variant == "suburban street":
            if rng.random() < 0.6:
                _wall(p, rng, -30, SPAN + 30, side * (half + 1.5), rng.uniform(0.8, 1.5), "fence",
                      0.05, gap=0.4)
            _houses(p, rng, -30, SPAN + 30, side, (half + 4.0, half + 10.0), (1, 3))
            x, y = _poisson_xy(rng, 0.005, half + 2, half + 12, sides=(side,))
            _broadleaves(p, rng, x, y, (3.0, 8.0))
        else:
            _blocks(p, rng, -40, SPAN + 40, side, (half + 6, half + 15), (10, 14), (8.5, 16), (20, 45),
                    (8, 20))
            _parked_rows(p, rng, 0, SPAN, side * (half + 3.0), rng.uniform(0.2, 0.8), np.pi / 2)
    lane = 0.4 if variant == "narrow lane" else 0.8
    if half - 1.0 >= _clear(lane):  # cars parked along the kerb, where the street is wide enough
        n = rng.poisson(SPAN / 50)
        _vehicles(p, rng, rng.uniform(0, SPAN, n), rng.choice([-1, 1], n) * (half - 1.0), 0.0)
    _lamps(p, rng, 0, SPAN, half + 0.3, rng.uniform(25, 45), (5.0, 7.0))
    return Area(p, (30.0, SPAN - 30.0), lane)


def urban(rng) -> Area:
    p = MeshParts()
    variant = rng.choice(["canyon", "avenue", "square", "arcade"])
    half = {"canyon": (3.5, 6.0), "avenue": (10.0, 20.0), "square": (5.0, 8.0), "arcade": (4.0, 7.0)}[variant]
    half = rng.uniform(*half)
    walk = rng.uniform(2.5, 6.0)
    _ground(p, -half, half, "asphalt")
    _ground(p, half, EDGE, "concrete", 0.12)
    _ground(p, -EDGE, -half, "concrete", 0.12)
    x = np.arange(0, SPAN, 6.0)
    p.add(*instances("box", np.column_stack([x, np.zeros(len(x)), np.zeros(len(x))]), (3.0, 0.15, 0.01)),
          M["lane"])
    start = rng.uniform(60, SPAN - 120)
    square = (start, start + rng.uniform(40, 90))  # where the square opens, if it is one
    stretches = ((-60, square[0]), (square[1], SPAN + 60)) if variant == "square" else ((-60, SPAN + 60),)
    for side in (-1, 1):
        front = (half + walk, half + walk + 1.0)
        for a, b in stretches:
            _blocks(p, rng, a, b, side, front, (15, 30), (12, 60), (12, 40), (0, 4), glass=0.3)
        if variant == "square":  # buildings across the square, far back
            _blocks(p, rng, square[0], square[1], side, (half + 35, half + 60), (15, 30), (15, 50),
                    (15, 30), (0, 5))
        if variant == "arcade":  # a colonnade before the facades
            x = np.arange(-60, SPAN + 60, rng.uniform(4, 6))
            p.add(*instances("box", np.column_stack([x, np.full(len(x), side * (half + walk - 1.5)),
                                                     np.zeros(len(x))]), (0.5, 0.5, 4.0)), M["concrete"])
        _lamps(p, rng, 0, SPAN, side * (half + 0.5), rng.uniform(15, 30), (6.0, 10.0))
    lane = 1.0
    if variant == "avenue":  # a planted median, the scanning vehicle in one carriageway
        median = rng.choice([-1, 1]) * rng.uniform(_clear(lane) + 1.0, half - 3.0)
        p.add(*quad(-EDGE, SPAN + EDGE, median - 1.5, median + 1.5, 0.15), M["grass"])
        x = np.arange(0, SPAN, rng.uniform(7, 14))
        _broadleaves(p, rng, x, np.full(len(x), median), (5.0, 10.0))
    _pedestrians(p, rng, rng.poisson(40), half + 0.5, half + walk)
    _traffic(p, rng, half, rng.uniform(3.0, 10.0), lane)
    return Area(p, (30.0, SPAN - 30.0), lane)


BUILDERS = {"coast": coast, "forest": forest, "parking_in": parking_in,
            "parking_out": parking_out, "residential": residential, "urban": urban}
