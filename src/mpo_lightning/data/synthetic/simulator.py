"""A Velodyne HDL-32E simulator: Open3D ray casting of procedural areas, with a sensor model.

Sensor model (after CARLA's and BlenSor's LiDAR models): Gaussian range noise plus a fixed
per-laser bias, random drop-out plus a per-material no-return chance, glass that returns
only near normal incidence, porous fences and foliage whose gaps show what lies behind,
intensity from the material's reflectivity, the incidence angle, a range fall-off and
log-normal speckle (calibrated against real HDL-32E scans), retro-reflectors reading high,
and the roof of the vehicle under the sensor (closer than the minimum range, so the lowest
ring reads nothing, as in the real panoramas).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np

from ... import CATEGORIES
from ..projection import HDL32E, Sensor, beam_directions
from .scenes import BUILDERS, DROP, MIN_INCIDENCE_COS, PASS, REFLECTIVITY

SENSOR_HEIGHT = 1.9  # metres above the road: roof mount on a car
RANGE_SIGMA = 0.015  # metres
LASER_BIAS_SIGMA = 0.01  # metres, fixed per laser
BASE_DROP = 0.01
# Holes and tilt: a mount that is not level (per set), pitch and roll from the road (per scan),
# per-laser elevation offsets of this unit (as in an HDL-32E's calibration file), and returns
# lost the more the weaker and the farther they are; the hole rates are fitted to the real scans
# of ../shared/real (docs/simulator.md, "Realism"): isolated one-pixel holes 0.48-0.87 % per
# category (real: 0.46-0.80 %), urban's missing share 0.126 (real streets: 0.115-0.131).
MOUNT_TILT_SIGMA = 0.3  # degrees, per set
ROAD_TILT_SIGMA = 0.4  # degrees, per scan
BEAM_OFFSET_SIGMA = 0.1  # degrees, per laser
WEAK_DROP, WEAK_COUNTS = 0.3, 2.0  # drop chance of a 0-count return, its fall with counts
FAR_DROP = 0.05  # drop chance at the maximum range, quadratic in range
GAP_STEP = 0.05  # metres: where a ray through a porous surface's gap starts again
STEP = 5.0  # metres between scans: 36 km/h at the 2 Hz the paper recorded at

# Scans per set (rows: categories, columns: sets 1-10): the Sparse MPO distribution table.
PAPER_COUNTS = np.array([
    [511, 254, 571, 221, 314, 376, 872, 506, 386, 287],
    [440, 824, 980, 707, 730, 720, 439, 311, 797, 531],
    [520, 357, 274, 873, 583, 343, 466, 592, 344, 428],
    [874, 579, 388, 370, 477, 536, 581, 563, 460, 617],
    [674, 787, 667, 724, 563, 973, 717, 720, 977, 662],
    [490, 572, 587, 487, 410, 566, 712, 565, 606, 739],
])
SIM_VERSION = 6  # bump when the scenes or the sensor model change: caches rebuild
# The intensity model (return_intensity), fitted by a grid search to the real HDL-32E scans of
# ../shared/real/ (intensity / 255 over a panorama's returns: median, 90th and 99th
# percentiles of the nuScenes and pcap streets for urban, residential and parking_out, of the
# indoor scan for parking_in; docs/simulator.md, "Realism"). v1 read two to five times too bright.
INTENSITY = {"gain": 0.9, "near": 5.0, "power": 1.5, "speckle": 0.4, "floor": 1.0}
PRESETS = {"tiny": 4, "quick": 20, "small": 30, "medium": 60, "full": None}
N_SETS = PAPER_COUNTS.shape[1]  # sets per category: an area's number past them names a set's other areas
MAX_AREAS_PER_SET = 16  # a set's scans are simulated area by area (build.py), each area built once


# Sim-to-real domain randomisation of the simulated sensor (``data.randomize``), per scan:
# what the simulator cannot know of a real one. Absent or null: the HDL-32E on a car roof.
RANDOMIZE_KEYS = ("mount_height", "roof_rings", "sensors", "rotation_hz", "falloff", "laser_gain",
                  "speckle", "albedo", "open_streets", "variety", "areas_per_set")
# the options that change only the reported intensity (not which returns are lost)
INTENSITY_KEYS = ("falloff", "laser_gain", "speckle", "albedo")

# the [lo, hi] options: (type, least lo, greatest hi, unit)
RANGES = {"mount_height": (float, 0.2, 5, " metres"), "roof_rings": (int, 0, 8, ""),
          "rotation_hz": (float, 2, 30, ""), "falloff": (float, 0, 4, ""), "speckle": (float, 0, 1.5, "")}
# the options of one number in (0, 1]: what the number is
UNIT_OPTIONS = {"laser_gain": "a log-normal sigma", "albedo": "a log-normal sigma",
                "open_streets": "a share of areas", "variety": "a share of areas"}


def check_randomize(spec: dict | None) -> dict:
    """``data.randomize`` as a dict of its set keys, each checked: ``mount_height: [lo, hi]``
    metres above the road (uniform), ``roof_rings: [lo, hi]`` of the lowest rings the vehicle
    hides (0: a handheld or a robot's mast; 1: a car roof, as the default), ``sensors``: a
    list of presets, one drawn per scan and projected onto 32 x 384 as a real scan of it is;
    ``rotation_hz: [lo, hi]``: the spin rate (uniform), which sets the firings per turn (the
    presets' are at 10 Hz; nuScenes' HDL-32E spins at 20: 1,084 firings); ``falloff: [lo, hi]``:
    the power of the intensity's fall-off with range past 5 m (uniform; the default's 1.5,
    while real Velodyne and KITTI intensities keep about level from 3 to 30 m);
    ``laser_gain: sigma``: each laser's own gain, log-normal per scan (a real unit's lasers
    differ: rows of a real panorama stand out brighter or darker than their neighbours);
    ``speckle: [lo, hi]``: the sigma of the per-return log-normal speckle (uniform per scan;
    the default's 0.4, while along one real surface the intensity varies far less);
    ``albedo: sigma``: each object's own reflectivity factor, log-normal (a real street's
    facades, cars and trunks each read brighter or darker than their material's mean). The
    intensity options change what the sensor reports, never which returns are lost: the
    depth stays the default's. ``open_streets: share``: that share of the urban areas (drawn
    per area) built as open streets (:func:`~.scenes.urban`): the building line 10-40 m back
    behind rows of big trees, where v6's cities are walls of facades at the walk.
    ``variety: share``: that share of every category's areas (drawn per area) built from
    :mod:`.variety`'s layouts (promenades, quays, cliffs and dunes; clearings, tracks, conifers
    and cut banks; halls, open decks and small garages; lots between buildings, with islands,
    bays along a street and at a store; front gardens, lanes, flats and detached houses;
    canyons, medians, squares and arcades): the categories' variety, where v6 has one layout
    each. ``areas_per_set: k``: each set's scans from k areas instead of one (scan i from
    area i mod k, each drawn by the category's own builder from a generator of its own): k
    times the layouts for the same scans, each area driven a k-th as far."""
    from ...core.errors import ConfigError
    from ..sensors import SENSORS

    spec = {k: v for k, v in dict(spec or {}).items() if v is not None}
    unknown = sorted(set(spec) - set(RANDOMIZE_KEYS))
    if unknown:
        raise ConfigError(f"data.randomize.{unknown[0]}: no such option ({', '.join(RANDOMIZE_KEYS)})")
    out = {}
    for key, (cast, low, high, unit) in RANGES.items():  # [lo, hi] options, uniform per scan
        if key in spec:
            lo, hi = (cast(v) for v in spec[key])
            if not low <= lo <= hi <= high:
                raise ConfigError(f"data.randomize.{key}={spec[key]}: [lo, hi]{unit}, "
                                  f"{low:g} <= lo <= hi <= {high:g}")
            out[key] = [lo, hi]
    for key, what in UNIT_OPTIONS.items():
        if key in spec:
            value = float(spec[key])
            if not 0 < value <= 1:
                raise ConfigError(f"data.randomize.{key}={spec[key]}: {what} in (0, 1]")
            out[key] = value
    if "areas_per_set" in spec:
        k = spec["areas_per_set"]
        if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= MAX_AREAS_PER_SET:
            raise ConfigError(f"data.randomize.areas_per_set={k!r}: an integer, "
                              f"1 <= k <= {MAX_AREAS_PER_SET}")
        if k > 1:  # one: the default's one area a set, the cache of before the option existed
            out["areas_per_set"] = k
    if "sensors" in spec:
        names = [str(n) for n in spec["sensors"]]
        bad = [n for n in names if n not in SENSORS]
        if bad or not names:
            raise ConfigError(f"data.randomize.sensors: {bad[0] if bad else 'empty'} is not a preset "
                              f"({', '.join(SENSORS)})")
        out["sensors"] = names
    return out


def scan_setting(spec: dict, category: str, set_index: int, scan_index: int, seed: int,
                 sensor: Sensor) -> tuple[Sensor, float, int, dict]:
    """The sensor, mount height, hidden rings and intensity model (:func:`simulate_scan`'s
    ``intensity``) of one scan under ``spec`` (:func:`check_randomize`), drawn from the scan's
    own generator: the same scan the same."""
    from ..sensors import SENSORS

    if not spec:
        return sensor, SENSOR_HEIGHT, 1, {}
    rng = np.random.default_rng([seed, CATEGORIES.index(category), set_index, 4, scan_index])
    if "sensors" in spec:  # the preset's beams and firings, the output grid the model's
        chosen = SENSORS[spec["sensors"][int(rng.integers(len(spec["sensors"])))]]
        sensor = Sensor(**{**chosen.__dict__, "height": sensor.height, "width": sensor.width})
    if "rotation_hz" in spec:  # the same beams, more or fewer firings a turn
        hz = float(rng.uniform(*spec["rotation_hz"]))
        sensor = Sensor(**{**sensor.__dict__, "n_columns": int(round(sensor.n_columns * 10.0 / hz))})
    height = float(rng.uniform(*spec["mount_height"])) if "mount_height" in spec else SENSOR_HEIGHT
    rings = int(rng.integers(spec["roof_rings"][0], spec["roof_rings"][1] + 1)) if "roof_rings" in spec else 1
    intensity = {}
    if "falloff" in spec:
        intensity["power"] = float(rng.uniform(*spec["falloff"]))
    if "laser_gain" in spec:
        intensity["laser_gains"] = np.exp(rng.normal(0, spec["laser_gain"], sensor.n_rings))
    if "speckle" in spec:
        intensity["speckle"] = float(rng.uniform(*spec["speckle"]))
    if "albedo" in spec:
        intensity["albedo"] = spec["albedo"]
    return sensor, height, rings, intensity


def scans_per_set(preset: str) -> np.ndarray:
    """(6, 10) scan counts of a size preset: ``tiny``, ``quick``, ``small``, ``medium`` or
    ``full`` (the paper's)."""
    if preset not in PRESETS:
        from ...core.errors import ConfigError

        raise ConfigError(f"data.preset={preset!r}: choose one of {', '.join(PRESETS)}")
    n = PRESETS[preset]
    return PAPER_COUNTS.copy() if n is None else np.full_like(PAPER_COUNTS, n)


@dataclass
class _Scene:
    raycaster: object
    materials: np.ndarray
    x_range: tuple[float, float]
    lane: float
    triangles: np.ndarray | None = None
    seed: tuple = ()

    @cached_property
    def object_z(self) -> np.ndarray:
        """Per triangle, a standard normal drawn once per object (a connected piece of mesh),
        for ``albedo``: computed on first use (a forest's 8,000 trunks and crowns: 1.6 s)."""
        import open3d as o3d

        corners = np.zeros((int(self.triangles.max()) + 1, 3))  # the mesh's connectivity alone
        mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(corners),
                                         o3d.utility.Vector3iVector(self.triangles.astype(np.int32)))
        objects = np.asarray(mesh.cluster_connected_triangles()[0])
        return np.random.default_rng(self.seed).standard_normal(objects.max() + 1).astype(np.float32)[objects]


def is_open_street(category: str, set_index: int, seed: int, share: float) -> bool:
    """Whether ``data.randomize.open_streets=share`` builds this area as an open street: drawn
    per area from its own generator, so a share takes a subset of the areas a larger one takes."""
    return (category == "urban" and share > 0
            and np.random.default_rng([seed, CATEGORIES.index(category), set_index, 6]).random() < share)


def is_variety_area(category: str, set_index: int, seed: int, share: float) -> bool:
    """Whether ``data.randomize.variety=share`` builds this area from :mod:`.variety`: of every
    ten areas of a category (a dataset's ten sets), round(10 x share) drawn by a permutation
    of their own, so each category gets its share exactly and a share takes a subset of the
    areas a larger one takes."""
    if share <= 0:
        return False
    block, position = divmod(int(set_index), N_SETS)
    order = np.random.default_rng([seed, CATEGORIES.index(category), block, 8]).permutation(10)
    return bool(order[position] < round(10 * share))


def scan_area(set_index: int, scan_index: int, areas_per_set: int = 1) -> tuple[int, int]:
    """Which area a set's scan is of, and how far along its drive: with ``areas_per_set`` k,
    scan i is the (i // k)-th of area i mod k. Area 0 is the set's own (its number the set's);
    area a > 0 is numbered ``set_index + N_SETS * a``, so that it draws its layout, mount,
    open street and variety from generators no set's own area uses. k = 1: the set's one area."""
    a, along = int(scan_index) % int(areas_per_set), int(scan_index) // int(areas_per_set)
    return int(set_index) + N_SETS * a, along


WORLDS = ("embedded", "heldout")  # heldout: .heldout's areas, never trained on


def world_builders(world: str) -> dict:
    """The area builders of a world: the embedded one (:mod:`.scenes`) or the held-out one."""
    if world not in WORLDS:
        from ...core.errors import ConfigError

        raise ConfigError(f"data.world={world!r}: choose {' or '.join(WORLDS)}")
    if world == "heldout":
        from . import heldout

        return heldout.BUILDERS
    return BUILDERS


@lru_cache(maxsize=8)
def _scene(category: str, set_index: int, seed: int, open_street: bool = False,
           world: str = "embedded", variety: bool = False) -> _Scene:
    import open3d as o3d
    import open3d.core as o3c

    # the held-out world's areas from generators of their own: no embedded area's numbers
    extra = [7] if world == "heldout" else []
    rng = np.random.default_rng([seed, CATEGORIES.index(category), set_index, 1, *extra])
    builders = world_builders(world)
    if variety:
        from .variety import BUILDERS as VARIETY

        area = VARIETY[category](rng)
    else:
        area = builders[category](rng, open_street=True) if open_street else builders[category](rng)
    vertices, triangles, materials = area.parts.merged()
    raycaster = o3d.t.geometry.RaycastingScene()
    raycaster.add_triangles(o3c.Tensor(vertices), o3c.Tensor(triangles))
    return _Scene(raycaster, materials, area.x_range, area.lane, triangles,
                  (seed, CATEGORIES.index(category), set_index, 5))


@lru_cache(maxsize=8)
def _rays(sensor: Sensor, seed: int, roof_rings: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Beam directions (sensor frame, with this unit's per-laser elevation offsets), the range
    at which the vehicle blocks each, and the per-laser range bias of this simulated unit."""
    offsets = np.random.default_rng([seed, 98]).normal(0, BEAM_OFFSET_SIGMA, sensor.n_rings)
    d = beam_directions(sensor, elevation_offsets=offsets)
    # The mount hides the lowest beams (one on a roof): they meet the vehicle closer than the
    # minimum range.
    t_roof = np.full(len(d), np.inf, np.float32)
    if roof_rings:
        t_roof[-roof_rings * sensor.n_columns:] = 0.8 * sensor.min_range
    bias = np.random.default_rng([seed, 99]).normal(0, LASER_BIAS_SIGMA, sensor.n_rings)
    return d, t_roof, np.repeat(bias, sensor.n_columns).astype(np.float32)


def _pose(scene: _Scene, rng: np.random.Generator, scan_index: int) -> tuple[float, float, float]:
    """Back and forth along the area's road: x, y, yaw of the vehicle for this scan."""
    x0, x1 = scene.x_range
    span = max(x1 - x0, 1.0)
    travelled = scan_index * STEP + rng.uniform(0, STEP)
    lap, along = divmod(travelled, span)
    forward = int(lap) % 2 == 0
    x = x0 + (along if forward else span - along)
    y = rng.uniform(-scene.lane, scene.lane) + (-1.0 if forward else 1.0) * min(scene.lane, 1.5)
    yaw = (0.0 if forward else np.pi) + rng.normal(0, 0.12)
    return x, y, yaw


def return_intensity(reflectivity: np.ndarray, cos_incidence: np.ndarray, t: np.ndarray,
                     rng: np.random.Generator, power: float | None = None,
                     speckle: float | None = None, factor: np.ndarray | float = 1.0
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Intensities 0-255 of returns from the material's reflectivity, the incidence, a range
    fall-off, log-normal speckle and the receiver's noise floor (``INTENSITY``): the return's
    energy, which decides whether a weak return is lost, and what the sensor reports, the
    same but for the fall-off's ``power``, the ``speckle`` sigma and a ``factor`` per return
    (a laser's gain, an object's albedo) where the scan randomises them. Both from one draw
    of the noise, so that with no randomisation they are equal."""
    z = rng.standard_normal(len(t))  # what rng.lognormal(mean, sigma) draws
    floor = rng.normal(0, INTENSITY["floor"], len(t))

    def counts(model, scale):
        sigma = model["speckle"]
        return np.clip(np.rint(_intensity_mean(reflectivity, cos_incidence, t, **model) * scale
                               * np.exp(-0.5 * sigma ** 2 + sigma * z) + floor), 0, 255)

    reported = {**INTENSITY, **{k: v for k, v in (("power", power), ("speckle", speckle)) if v is not None}}
    return counts(INTENSITY, 1.0), counts(reported, factor)


def _intensity_mean(reflectivity, cos_incidence, t, gain, near, power, speckle, floor):
    # flat to `near` metres (the receiver saturates close in), then ~ t^-power
    falloff = (near / np.maximum(t, near)) ** power
    return 255.0 * gain * reflectivity * (0.2 + 0.8 * cos_incidence) * falloff


def simulate_scan(category: str, set_index: int, scan_index: int, seed: int = 0,
                  sensor: Sensor = HDL32E, height: float = SENSOR_HEIGHT,
                  roof_rings: int = 1, with_rays: bool = False, intensity: dict | None = None,
                  open_streets: float = 0.0, world: str = "embedded", variety: float = 0.0,
                  areas_per_set: int = 1):
    """One simulated scan of ``category``'s area ``set_index``: float32 (N, 4) points
    (x, y, z in the sensor frame, metres; intensity 0-255), from a sensor ``height`` metres
    above the road whose lowest ``roof_rings`` rings the vehicle hides. Deterministic in its
    arguments. ``with_rays``: also each point's ray, ``ring * n_columns + firing`` (ring 0 the
    top beam), as a real scan's ring and firing fields say them. ``intensity``: the
    randomised intensity model of :func:`scan_setting` (``power``: the fall-off's exponent;
    ``laser_gains``: one gain per ring). ``open_streets``: the share of urban areas built as
    open streets (:func:`is_open_street`; the embedded world's option). ``variety``: the share
    of areas built from :mod:`.variety`'s layouts (:func:`is_variety_area`; the embedded world's
    option; an area drawn for both is a variety area). ``world``: embedded, or heldout
    (:mod:`.heldout`: never trained on). ``areas_per_set``: the set's scans from that many
    areas (:func:`scan_area`), each with its own layout, mount and drive."""
    if category not in BUILDERS:
        from ...core.errors import ConfigError

        raise ConfigError(f"unknown category {category!r}: choose from {', '.join(CATEGORIES)}")
    area, along = scan_area(set_index, scan_index, areas_per_set)
    varied = world == "embedded" and is_variety_area(category, area, int(seed), variety)
    open_street = (world == "embedded" and not varied
                   and is_open_street(category, area, int(seed), open_streets))
    scene = _scene(category, area, int(seed), open_street, world, varied)
    rng = np.random.default_rng([seed, CATEGORIES.index(category), set_index, 2, scan_index])
    x, y, yaw = _pose(scene, rng, along)
    d, t_roof, bias = _rays(sensor, int(seed), int(roof_rings))
    # the rays leave a tilted sensor; the points are measured in its own frame (d * t)
    mount = np.random.default_rng([seed, CATEGORIES.index(category), area, 3]).normal(
        0, MOUNT_TILT_SIGMA, 2)
    tilted = d @ _tilt(*(mount + rng.normal(0, ROAD_TILT_SIGMA, 2))).T

    c, s = np.cos(yaw), np.sin(yaw)
    world = np.empty((len(d), 6), np.float32)
    world[:, 0], world[:, 1], world[:, 2] = x, y, height
    # Sensor frame to world: +y ahead of the vehicle (yaw 0 drives along +x).
    world[:, 3] = c * tilted[:, 1] + s * tilted[:, 0]
    world[:, 4] = s * tilted[:, 1] - c * tilted[:, 0]
    world[:, 5] = tilted[:, 2]
    t, material, normal, primitive = _cast(scene, world, rng)
    hit_scene = np.isfinite(t)
    cos_inc = np.abs(np.einsum("ij,ij->i", normal, world[:, 3:]))
    reflect = REFLECTIVITY[material]

    roof = t_roof < t
    t = np.where(roof, t_roof, t)
    reflect = np.where(roof, 0.3, reflect)
    cos_inc = np.where(roof, np.abs(d[:, 2]), cos_inc)
    hit = np.isfinite(t) & (t < sensor.max_range)
    t = t[hit] + bias[hit] + rng.normal(0, RANGE_SIGMA, int(hit.sum())).astype(np.float32)
    model = intensity or {}
    factor = np.ones(int(hit.sum()), np.float32)
    if "laser_gains" in model:  # rays are ring-major: ring * n_columns + firing
        factor *= model["laser_gains"][np.flatnonzero(hit) // sensor.n_columns]
    if "albedo" in model:  # the roof and the returns of nothing keep 1
        on = hit_scene[hit] & ~roof[hit]
        factor[on] *= np.exp(model["albedo"] * scene.object_z[primitive[hit][on]])
    energy, intensity = return_intensity(reflect[hit], cos_inc[hit], t, rng, model.get("power"),
                                         model.get("speckle"), factor)
    # lost returns: at random, by material (glass, foliage), and the weaker and farther the more
    lost = (BASE_DROP + np.where(hit_scene[hit], DROP[material[hit]], 0.0)
            + WEAK_DROP * np.exp(-energy / WEAK_COUNTS)
            + FAR_DROP * (t / sensor.max_range) ** 2)
    lost[hit_scene[hit] & (cos_inc[hit] < MIN_INCIDENCE_COS[material[hit]])] = 1.0  # mirrored away
    keep = roof[hit] | (rng.random(len(t)) >= lost)
    points = np.empty((int(keep.sum()), 4), np.float32)
    points[:, :3] = d[hit][keep] * t[keep, None]
    points[:, 3] = intensity[keep]
    if with_rays:
        return points, np.flatnonzero(hit)[keep]
    return points


def _cast(scene: _Scene, rays: np.ndarray, rng: np.random.Generator):
    """Range, material, normal and triangle (-1: none) of each ray's first return. A ray that meets a porous
    surface (a fence, foliage) goes through one of its gaps with that material's PASS chance
    and returns from what lies behind."""
    import open3d.core as o3c

    def cast(r):
        hit = scene.raycaster.cast_rays(o3c.Tensor(r))
        t = hit["t_hit"].numpy()
        found = np.isfinite(t)
        primitive = np.where(found, hit["primitive_ids"].numpy().astype(np.int64), -1)
        material = np.where(found, scene.materials[np.maximum(primitive, 0)], 0)
        return t, material, hit["primitive_normals"].numpy(), primitive

    t, material, normal, primitive = cast(rays)
    through = np.flatnonzero(np.isfinite(t) & (rng.random(len(t)) < PASS[material]))
    if len(through):
        ahead = t[through] + GAP_STEP  # restart just past the surface
        behind = rays[through].copy()
        behind[:, :3] += behind[:, 3:] * ahead[:, None]
        t2, m2, n2, p2 = cast(behind)
        t[through], material[through], normal[through], primitive[through] = t2 + ahead, m2, n2, p2
    return t, material, normal, primitive


def _tilt(pitch_deg: float, roll_deg: float) -> np.ndarray:
    """Rotation of the sensor frame (x right, y ahead, z up) by a pitch about x and a roll
    about y, in degrees."""
    p, r = np.radians(pitch_deg), np.radians(roll_deg)
    pitch = np.array([[1, 0, 0], [0, np.cos(p), -np.sin(p)], [0, np.sin(p), np.cos(p)]])
    roll = np.array([[np.cos(r), 0, np.sin(r)], [0, 1, 0], [-np.sin(r), 0, np.cos(r)]])
    return (roll @ pitch).astype(np.float32)
