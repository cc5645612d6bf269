"""Procedural areas of the six place categories, built from shared blocks.

Each area is a stretch of road along +x (the drive) with elements on both sides; ``y`` is
lateral, ``z`` up, ground at z = 0. Every set of a category is one area with its own seed,
layout and mix of elements, drawn from ranges that overlap between neighbouring categories
(low-rise urban vs. residential, sparse forest vs. coast, open garages vs. outdoor lots).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .meshes import MeshParts, instances, quad

# Material table: (name, reflectivity in [0, 1], chance that a ray hitting it gives no return,
# chance that it passes through a gap to what lies behind). Fences and foliage are porous, so
# their gaps show the background rather than a hole; "slab" is a garage's smooth floor and
# ceiling, with a higher drop-out than rough concrete for the beams its smooth face mirrors
# away (v5: parking_in's isolated holes, against the indoor scan's).
MATERIALS = (
    ("asphalt", 0.10, 0.02, 0.0), ("concrete", 0.30, 0.02, 0.0), ("grass", 0.38, 0.03, 0.0),
    ("bark", 0.30, 0.03, 0.0), ("leaves", 0.50, 0.05, 0.3), ("car", 0.22, 0.06, 0.0),
    ("glass", 0.08, 0.03, 0.0), ("metal", 0.45, 0.05, 0.0), ("wall", 0.21, 0.02, 0.0),
    ("roof", 0.18, 0.03, 0.0), ("retro", 0.97, 0.00, 0.0), ("fence", 0.30, 0.03, 0.55),
    ("sand", 0.45, 0.02, 0.0), ("person", 0.30, 0.05, 0.0), ("lane", 0.75, 0.01, 0.0),
    ("slab", 0.30, 0.10, 0.0),
)
M = {name: i for i, (name, *_) in enumerate(MATERIALS)}
REFLECTIVITY = np.array([m[1] for m in MATERIALS], np.float32)
DROP = np.array([m[2] for m in MATERIALS], np.float32)
PASS = np.array([m[3] for m in MATERIALS], np.float32)
# Mirror-like materials return only this near normal incidence (the cosine of the angle) and
# pass the beam elsewhere; with no interiors behind them, that is no return. Glass, ~45°: a
# per-return chance instead speckled facades with isolated holes that real scans lack.
MIN_INCIDENCE_COS = np.zeros(len(MATERIALS), np.float32)
MIN_INCIDENCE_COS[M["glass"]] = 0.7

LENGTH = 320.0  # metres of road per area
FAR = 160.0  # ground extends this far past the road: beyond the sensor's range


@dataclass
class Area:
    parts: MeshParts
    x_range: tuple[float, float]  # where the drive goes
    lane: float  # lateral half-spread of the vehicle's lane


def _scatter(rng, density, x0, x1, y0, y1, both=True):
    """Uniform random positions in a band beside the road (both sides when ``both``)."""
    n = rng.poisson(max(density, 0.0) * (x1 - x0) * (y1 - y0) * (2 if both else 1))
    x = rng.uniform(x0, x1, n)
    y = rng.uniform(y0, y1, n)
    if both:
        y = y * rng.choice([-1.0, 1.0], n)
    return x, y


def _row(rng, x0, x1, spacing, jitter=0.0, keep=1.0):
    """Positions every ``spacing`` metres along x, some left out."""
    x = np.arange(x0, x1, spacing)
    x = x + rng.uniform(-jitter, jitter, len(x))
    return x[rng.random(len(x)) < keep]


def ground(p: MeshParts, road_half: float, side: str = "grass", y_min: float = -FAR,
           road: str = "asphalt") -> None:
    p.add(*quad(-FAR, LENGTH + FAR, -road_half, road_half, 0.0), M[road])
    p.add(*quad(-FAR, LENGTH + FAR, road_half, FAR, 0.0), M[side])
    if y_min < -road_half:
        p.add(*quad(-FAR, LENGTH + FAR, y_min, -road_half, 0.0), M[side])


def lane_marks(p: MeshParts, rng, y: float = 0.0) -> None:
    x = np.arange(0, LENGTH, 9.0)
    v, f = instances("box", np.column_stack([x, np.full_like(x, y), np.zeros_like(x)]),
                     (3.0, 0.15, 0.02))
    p.add(v, f, M["lane"])


def trees(p: MeshParts, rng, x, y, trunk=(3.0, 7.0), crown=(1.5, 3.5), radius=(0.12, 0.35)):
    n = len(x)
    h = rng.uniform(*trunk, n)
    r = rng.uniform(*radius, n)
    c = rng.uniform(*crown, n)
    v, f = instances("cylinder", np.column_stack([x, y, np.zeros(n)]), np.column_stack([r, r, h]))
    p.add(v, f, M["bark"])
    v, f = instances("blob", np.column_stack([x, y, h + 0.5 * c]),
                     np.column_stack([c, c, c * rng.uniform(0.7, 1.2, n)]))
    p.add(v, f, M["leaves"])


def bushes(p: MeshParts, rng, x, y):
    r = rng.uniform(0.4, 1.3, len(x))
    v, f = instances("blob", np.column_stack([x, y, 0.3 * r]), np.column_stack([r, r, 0.8 * r]))
    p.add(v, f, M["leaves"])


def cars(p: MeshParts, rng, x, y, yaw=None):
    n = len(x)
    yaw = np.zeros(n) if yaw is None else np.broadcast_to(yaw, (n,)).astype(float)
    length = rng.uniform(3.6, 4.8, n)
    width = rng.uniform(1.6, 1.85, n)
    z0 = np.full(n, 0.25)
    v, f = instances("box", np.column_stack([x, y, z0]), np.column_stack([length, width,
                                                                           rng.uniform(0.7, 0.9, n)]),
                     yaw)
    p.add(v, f, M["car"])
    v, f = instances("box", np.column_stack([x, y, z0 + 0.75]),
                     np.column_stack([length * 0.55, width * 0.92, rng.uniform(0.45, 0.75, n)]), yaw)
    p.add(v, f, M["glass"] if rng.random() < 0.5 else M["car"])
    # Number plates read high, as retro-reflectors do.
    c, s = np.cos(yaw), np.sin(yaw)
    for sign in (-1.0, 1.0):
        px, py = x + sign * 0.5 * length * c, y + sign * 0.5 * length * s
        v, f = instances("box", np.column_stack([px, py, z0 + 0.2]), (0.05, 0.5, 0.15), yaw)
        p.add(v, f, M["retro"])


def people(p: MeshParts, rng, x, y):
    n = len(x)
    v, f = instances("box", np.column_stack([x, y, np.zeros(n)]),
                     np.column_stack([rng.uniform(0.3, 0.5, n), rng.uniform(0.4, 0.6, n),
                                      rng.uniform(1.5, 1.9, n)]), rng.uniform(0, np.pi, n))
    p.add(v, f, M["person"])


def poles(p: MeshParts, rng, x, y, height=(7.0, 10.0), sign=0.3):
    n = len(x)
    h = rng.uniform(*height, n)
    v, f = instances("cylinder", np.column_stack([x, y, np.zeros(n)]),
                     np.column_stack([np.full(n, 0.13), np.full(n, 0.13), h]))
    p.add(v, f, M["metal"])
    with_sign = rng.random(n) < sign
    v, f = instances("box", np.column_stack([x, y - 0.2 * np.sign(y), h * 0.3])[with_sign],
                     (0.6, 0.05, 0.6))
    p.add(v, f, M["retro"])


def wall_line(p: MeshParts, rng, y, height, material="wall", thickness=0.15, gaps=0.0,
              seg=(6.0, 20.0), x0=0.0, x1=LENGTH, z0=0.0):
    """A wall, fence or rail along x at lateral ``y``, broken by random gaps."""
    x = x0
    centers, sizes = [], []
    while x < x1:
        length = rng.uniform(*seg)
        if rng.random() >= gaps:
            centers.append((x + length / 2, y, z0))
            sizes.append((length, thickness, height))
        x += length + (rng.uniform(2.0, 5.0) if gaps else 0.0)
    if centers:
        p.add(*instances("box", np.array(centers), np.array(sizes)), M[material])


def buildings(p: MeshParts, rng, y_front, depth, height, length, gap, side, glass=0.0,
              material="wall", x0=-60.0, x1=LENGTH + 60.0, roofs=False, exclude=()):
    """A row of blocks whose faces stand at |y| = y_front on one side (side = +1 or -1);
    none overlaps an ``exclude`` interval of x (a cross street)."""
    centers, sizes, mats, x = [], [], [], x0
    while x < x1:
        ln = rng.uniform(*length)
        d = rng.uniform(*depth)
        h = rng.uniform(*height)
        setback = rng.uniform(*y_front)
        if not any(x < b and x + ln > a for a, b in exclude):
            centers.append((x + ln / 2, side * (setback + d / 2), 0.0))
            sizes.append((ln, d, h))
            mats.append(M["glass"] if rng.random() < glass else M[material])
        x += ln + rng.uniform(*gap)
    if not centers:
        return
    centers, sizes, mats = np.array(centers), np.array(sizes), np.array(mats)
    for m in np.unique(mats):
        sel = mats == m
        p.add(*instances("box", centers[sel], sizes[sel]), int(m))
    if roofs:
        rh = rng.uniform(1.5, 3.0, len(centers))
        top = centers.copy()
        top[:, 2] = sizes[:, 2]
        p.add(*instances("prism", top, np.column_stack([sizes[:, 0] + 0.6, sizes[:, 1] + 0.6, rh])),
              M["roof"])


def coast(rng) -> Area:
    p = MeshParts()
    road = rng.uniform(3.0, 4.2)
    shore = road + rng.uniform(1.0, 25.0)  # beyond it: the sea, which returns nothing
    p.add(*quad(-FAR, LENGTH + FAR, -road, road, 0.0), M["asphalt"])
    p.add(*quad(-FAR, LENGTH + FAR, road, FAR, 0.0), M["grass"])
    p.add(*quad(-FAR, LENGTH + FAR, -shore, -road, 0.0), M["sand" if rng.random() < 0.5 else "concrete"])
    lane_marks(p, rng)
    if rng.random() < 0.75:  # guard rail on posts
        wall_line(p, rng, -road - 0.6, 0.35, "metal", 0.1, gaps=0.1, z0=0.45)
    if rng.random() < 0.4:  # sea wall
        wall_line(p, rng, -shore, rng.uniform(0.6, 1.5), "concrete", 0.4)
    x, y = _scatter(rng, rng.uniform(0.001, 0.05), 0, LENGTH, road + 2.0, 70.0, both=False)
    trees(p, rng, x, y)
    if rng.random() < 0.7:
        buildings(p, rng, (rng.uniform(5.0, 20.0), 60.0), (7, 11), (4, 8), (8, 13), (5, 80), +1,
                  roofs=True)
    if rng.random() < 0.5:  # a hillside inland
        wall_line(p, rng, rng.uniform(15, 60), rng.uniform(5, 20), "grass", 8.0, gaps=0.3)
    px = _row(rng, 0, LENGTH, rng.uniform(30, 60), 5)
    poles(p, rng, px, np.full(len(px), road + 1.0))
    n = rng.poisson(LENGTH / rng.uniform(25, 80))
    cars(p, rng, rng.uniform(0, LENGTH, n), rng.choice([-1.7, 1.7], n))
    borrow(p, rng, "coast", road + 6.0)
    traffic(p, rng, road, rng.uniform(0.0, 0.03))
    return Area(p, (40.0, LENGTH - 40.0), 1.0)


def forest(rng) -> Area:
    p = MeshParts()
    road = rng.uniform(2.3, 3.5)
    ground(p, road, "grass")
    density = rng.uniform(0.005, 0.12)  # from a wooded field to dense woods
    x, y = _scatter(rng, density, -30, LENGTH + 30, road + 1.0, 60.0)
    if rng.random() < 0.4:  # one side thinned out, as at a forest edge
        keep = (y > 0) | (rng.random(len(y)) < 0.25)
        x, y = x[keep], y[keep]
    trees(p, rng, x, y, trunk=(2.0, 9.0), crown=(1.5, 4.5))
    x, y = _scatter(rng, rng.uniform(0.01, 0.08), -30, LENGTH + 30, road + 0.5, 40.0)
    bushes(p, rng, x, y)
    if rng.random() < 0.3:
        wall_line(p, rng, -road - 0.6, 0.35, "metal", 0.1, gaps=0.3, z0=0.45)
    if rng.random() < 0.25:  # a house or two in the woods
        buildings(p, rng, (10.0, 40.0), (7, 10), (4, 7), (8, 12), (40, 150), +1, roofs=True)
    n = rng.poisson(LENGTH / rng.uniform(40, 150))
    cars(p, rng, rng.uniform(0, LENGTH, n), rng.choice([-1.5, 1.5], n))
    borrow(p, rng, "forest", road + 4.0)
    traffic(p, rng, road, rng.uniform(0.0, 0.02))
    return Area(p, (40.0, LENGTH - 40.0), 0.8)


def _log_uniform(rng, lo: float, hi: float) -> float:
    return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))


def parking_in(rng) -> Area:
    p = MeshParts()
    # from a basement garage of a few bays to a deck, log-uniform (as many small as large):
    # a real indoor car park's walls may stand 5 m away, which decks alone never showed
    length = _log_uniform(rng, 25.0, 160.0)
    half_w = _log_uniform(rng, 6.0, 35.0)
    height = rng.uniform(2.2, 3.2)
    p.add(*quad(-FAR, LENGTH + FAR, -FAR, FAR, 0.0), M["slab"])
    p.add(*quad(-5, length + 5, -half_w - 1, half_w + 1, height), M["slab"])
    open_side = rng.random() < 0.5  # half-open decks see the street on one side
    for y, keep in ((half_w, not open_side), (-half_w, True)):
        if keep:
            wall_line(p, rng, y, height, "concrete", 0.3, x0=-5, x1=length + 5)
    if open_side:  # a parapet and the street outside
        wall_line(p, rng, half_w, 1.0, "concrete", 0.3, x0=-5, x1=length + 5)
        buildings(p, rng, (half_w + 10, half_w + 40), (10, 20), (6, 25), (10, 30), (2, 15), +1)
    for x in (-5.0, length + 5.0):
        v, f = instances("box", np.array([[x, 0, 0]]), np.array([[0.3, 2 * half_w, height]]))
        p.add(v, f, M["concrete"])
    spacing = rng.uniform(6.0, 9.0)
    px = np.arange(spacing / 2, length, spacing)
    py = np.concatenate([np.arange(3.5, half_w - 1, spacing), -np.arange(3.5, half_w - 1, spacing)])
    gx, gy = np.meshgrid(px, py)
    size = rng.uniform(0.5, 1.0)
    v, f = instances("box", np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)]),
                     (size, size, height))
    p.add(v, f, M["concrete"])
    beams = np.column_stack([np.full(len(py), length / 2), py, np.full(len(py), height - 0.5)])
    p.add(*instances("box", beams, (length, 0.4, 0.5)), M["concrete"])
    # Parking bays between the pillar lines, cars nose-in.
    occupancy = rng.uniform(0.25, 0.95)
    bx = np.arange(2.0, length - 2.0, 2.6)
    rows = np.concatenate([np.arange(6.0, half_w - 2.5, 11.0), -np.arange(6.0, half_w - 2.5, 11.0)])
    cx, cy = np.meshgrid(bx, rows)
    sel = rng.random(cx.size) < occupancy
    cars(p, rng, cx.ravel()[sel], cy.ravel()[sel], yaw=np.pi / 2)
    if rng.random() < 0.5:
        p.add(*instances("box", np.column_stack([px, np.full(len(px), 2.0), np.full(len(px), 1.8)]),
                         (0.8, 0.05, 0.4)), M["retro"])  # direction signs
    return Area(p, (8.0, length - 8.0), 0.8)


def parking_out(rng) -> Area:
    p = MeshParts()
    half_w = rng.uniform(10.0, 55.0)
    ground(p, half_w, "grass", road="asphalt")
    occupancy = rng.uniform(0.15, 0.9)
    rows = np.arange(4.5, half_w - 3, rng.uniform(5.5, 7.0))
    rows = np.concatenate([rows, -rows])
    bx = np.arange(0, LENGTH, 2.6)
    cx, cy = np.meshgrid(bx, rows)
    sel = rng.random(cx.size) < occupancy
    cars(p, rng, cx.ravel()[sel], cy.ravel()[sel], yaw=np.pi / 2)
    lx = _row(rng, 0, LENGTH, rng.uniform(20, 40), 2)
    for y in np.arange(-half_w + 8, half_w - 4, rng.uniform(18, 35)):
        poles(p, rng, lx, np.full(len(lx), y), height=(8, 12), sign=0.1)
    if rng.random() < 0.8:
        for side in (-1, 1):
            wall_line(p, rng, side * half_w, rng.uniform(1.2, 2.4), "fence", 0.05, gaps=0.1)
    x, y = _scatter(rng, rng.uniform(0.0, 0.02), 0, LENGTH, half_w + 1, half_w + 10)
    trees(p, rng, x, y)
    for side in (-1, 1):
        if rng.random() < 0.8:
            buildings(p, rng, (half_w + 3, half_w + 70), (10, 30), (5, 25), (10, 50), (5, 60), side,
                      glass=0.2)
    n = rng.poisson(LENGTH / 40)
    people(p, rng, rng.uniform(0, LENGTH, n), rng.uniform(-half_w, half_w, n))
    borrow(p, rng, "parking_out", half_w + 2.0)
    traffic(p, rng, 3.0, rng.uniform(0.0, 0.03))
    return Area(p, (40.0, LENGTH - 40.0), 2.5)


def residential(rng) -> Area:
    p = MeshParts()
    road = rng.uniform(2.0, 5.5)
    ground(p, road, "grass", road="asphalt")
    apartments = rng.random() < 0.3
    open_side = rng.choice([-1, 1]) if rng.random() < 0.25 else 0  # a field or a lot on one side
    for side in (-1, 1):
        if side == open_side:
            continue
        front = road + rng.uniform(1.5, 9.0)
        height = (7.0, 13.0) if apartments else (4.8, 6.5)
        buildings(p, rng, (front, front + 4.0), (7, 11), height, (7, 13), (1.0, 4.5), side,
                  roofs=not apartments, material="wall")
        buildings(p, rng, (front + 14, front + 20), (7, 11), height, (7, 13), (1.0, 6.0), side,
                  roofs=not apartments)
        if rng.random() < 0.85:  # block walls and fences along the front
            wall_line(p, rng, side * (road + 0.8), rng.uniform(0.9, 1.8),
                      "wall" if rng.random() < 0.6 else "fence", 0.15, gaps=0.25, seg=(4, 12))
    x, y = _scatter(rng, rng.uniform(0.002, 0.03), 0, LENGTH, road + 1.0, road + 12.0)
    trees(p, rng, x, y, trunk=(1.5, 4.0), crown=(1.0, 2.5))
    px = _row(rng, 0, LENGTH, rng.uniform(25, 45), 3)
    poles(p, rng, px, np.full(len(px), road + 0.4), height=(8, 11), sign=0.2)
    n = rng.poisson(LENGTH / rng.uniform(20, 60))
    cars(p, rng, rng.uniform(0, LENGTH, n), rng.choice([-(road + 0.9), road + 0.9], n))
    n = rng.poisson(LENGTH / 50)
    people(p, rng, rng.uniform(0, LENGTH, n), rng.choice([-1, 1], n) * (road + 0.5))
    borrow(p, rng, "residential", road + 10.0)
    traffic(p, rng, road, rng.uniform(0.0, 0.03))
    return Area(p, (40.0, LENGTH - 40.0), 0.6)


def urban(rng, open_street: bool = False) -> Area:
    """``open_street`` (``data.randomize.open_streets``): the building line 10-40 m behind the
    walk, broken by wide gaps, with big canopy trees along the kerb and, in half of them, a
    second row in front of the buildings: a real tree-lined avenue or a wide intersection. Its
    draws happen only in its own branches, so a default area is as before."""
    p = MeshParts()
    # v6: up to a boulevard (3 lanes each way) with wide walks; v5's widest was 11 + 5 m
    road = rng.uniform(3.5, 12.0)
    walk = rng.uniform(2.5, 8.0)
    ground(p, road, "concrete", road="asphalt")
    lane_marks(p, rng, 0.0)
    lane_marks(p, rng, road / 2)
    low, high = sorted(rng.uniform(5.0, 60.0, 2))  # low-rise streets look residential
    glass = rng.uniform(0.15, 0.7)
    # v6: cross streets every block, where the view opens (v5's rows of buildings were unbroken,
    # and a real street with far views at an intersection read as forest). Blocks down the
    # cross streets, 20-70 m out, darkened urban's intensity to 0.55-0.7 of the real streets'.
    cross = [(c - w / 2, c + w / 2) for c, w in zip(_row(rng, 0, LENGTH, rng.uniform(60, 160), 15),
                                                  rng.uniform(12.0, 30.0, 8))]
    front, gap = road + walk, (0.0, 3.0)
    if open_street:
        front, gap = front + rng.uniform(10.0, 40.0), (2.0, 25.0)
    for side in (-1, 1):
        buildings(p, rng, (front, front + 2.0), (15, 30), (low, high + 8.0),
                  (10, 40), gap, side, glass=glass, material="concrete", exclude=cross)
    px = _row(rng, 0, LENGTH, rng.uniform(15, 30), 2)
    for side in (-1, 1):
        poles(p, rng, px, np.full(len(px), side * (road + 0.5)), height=(6, 10), sign=0.5)
    if open_street:  # big canopy trees along the kerb, and often a second row at the verge's back
        for side in (-1, 1):
            rows = [road + rng.uniform(1.0, 2.5)]
            if rng.random() < 0.5:
                rows.append(front - rng.uniform(2.0, 6.0))
            for y in rows:
                x = _row(rng, 0, LENGTH, rng.uniform(8.0, 16.0), 3.0, rng.uniform(0.4, 0.9))
                trees(p, rng, x, side * (y + rng.uniform(-1.0, 1.0, len(x))), trunk=(3.0, 8.0),
                      crown=(2.5, 6.0), radius=(0.25, 0.6))
    elif rng.random() < 0.6:  # v6: street trees in rows along both kerbs, canopies over the walk
        spacing, keep = rng.uniform(8.0, 18.0), rng.uniform(0.5, 1.0)
        for side in (-1, 1):
            x = _row(rng, 0, LENGTH, spacing, 1.5, keep)
            trees(p, rng, x, np.full(len(x), side * (road + rng.uniform(1.0, 2.0))), trunk=(2.5, 6.0),
                  crown=(1.5, 4.0))
    n = rng.poisson(LENGTH / rng.uniform(6, 20))
    cars(p, rng, rng.uniform(0, LENGTH, n), rng.uniform(-road + 1, road - 1, n))
    n = rng.poisson(LENGTH / rng.uniform(3, 15))
    side = rng.choice([-1, 1], n)
    people(p, rng, rng.uniform(0, LENGTH, n), side * rng.uniform(road + 0.5, road + walk, n))
    borrow(p, rng, "urban", road + walk)
    traffic(p, rng, road, rng.uniform(0.02, 0.08))
    return Area(p, (40.0, LENGTH - 40.0), road * 0.6)


# Real places overlap: a coast road runs past houses and trees, a low-rise street looks
# residential, a car park sees the street. Each side of an area may borrow its neighbours'
# elements (BORROW: chance per side), and every outdoor road carries traffic that hides what
# stands behind it.
NEIGHBOURS = {
    "coast": ("residential", "forest", "parking_out"),
    "forest": ("residential", "parking_out", "coast"),
    "parking_out": ("urban", "residential", "forest"),
    "residential": ("urban", "forest", "parking_out"),
    "urban": ("residential", "parking_out", "forest"),
}
BORROW = 0.6


def _houses(p, rng, side, y):
    buildings(p, rng, (y, y + 5.0), (7, 11), (4.8, 6.5), (7, 13), (1.0, 6.0), side, roofs=True,
              x0=rng.uniform(-60, 150), x1=rng.uniform(170, LENGTH + 60))


def _towers(p, rng, side, y):
    buildings(p, rng, (y, y + 3.0), (15, 30), (10, 40), (10, 40), (0.0, 3.0), side,
              glass=rng.uniform(0.1, 0.5), material="concrete", x0=rng.uniform(-60, 150),
              x1=rng.uniform(170, LENGTH + 60))


def _woods(p, rng, side, y):
    x, yy = _scatter(rng, rng.uniform(0.03, 0.1), rng.uniform(-30, 150), rng.uniform(170, LENGTH + 30),
                     y, y + 40.0, both=False)
    trees(p, rng, x, side * yy, trunk=(2.0, 9.0), crown=(1.5, 4.5))


def _lot(p, rng, side, y):
    rows = y + np.arange(0.0, rng.uniform(10, 30), rng.uniform(5.5, 7.0))
    bx = np.arange(rng.uniform(0, 100), rng.uniform(150, LENGTH), 2.6)
    cx, cy = np.meshgrid(bx, rows)
    sel = rng.random(cx.size) < rng.uniform(0.2, 0.9)
    cars(p, rng, cx.ravel()[sel], side * cy.ravel()[sel], yaw=np.pi / 2)


_ELEMENTS = {"residential": _houses, "urban": _towers, "forest": _woods, "parking_out": _lot,
             "coast": lambda p, rng, side, y: None}  # the sea: nothing to add


def borrow(p: MeshParts, rng, category: str, near: float) -> None:
    """Each side, with chance BORROW, a neighbouring category's elements from ``near`` metres
    out."""
    for side in (-1, 1):
        if rng.random() < BORROW:
            neighbour = NEIGHBOURS[category][rng.integers(len(NEIGHBOURS[category]))]
            _ELEMENTS[neighbour](p, rng, side, near + rng.uniform(0.0, 8.0))


def traffic(p: MeshParts, rng, road: float, density: float) -> None:
    """Cars and trucks on the road and at its edges (density: vehicles per metre)."""
    n = rng.poisson(density * LENGTH)
    cars(p, rng, rng.uniform(0, LENGTH, n), rng.uniform(-road, road, n) * 0.8)
    n = rng.poisson(density * LENGTH / 4)
    x, y = rng.uniform(0, LENGTH, n), rng.choice([-1.0, 1.0], n) * rng.uniform(0.3, 0.9, n) * road
    v, f = instances("box", np.column_stack([x, y, np.full(n, 0.4)]),
                     np.column_stack([rng.uniform(6, 12, n), np.full(n, 2.5), rng.uniform(2.5, 3.6, n)]))
    p.add(v, f, M["car"])


BUILDERS = {"coast": coast, "forest": forest, "parking_in": parking_in,
            "parking_out": parking_out, "residential": residential, "urban": urban}
