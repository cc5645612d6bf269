"""The paper's augmentation, batched on the device: random horizontal flip, then a random
circular shift of 0..W-1 columns (a yaw rotation of the panorama)."""

from __future__ import annotations

import torch


def flip_and_shift(x: torch.Tensor, flip: torch.Tensor, shift: torch.Tensor) -> torch.Tensor:
    """Per image n: ``roll(flip(x[n]) if flip[n] else x[n], shift[n], dims=-1)``, in one gather."""
    width = x.shape[-1]
    cols = torch.arange(width, device=x.device)
    src = (cols[None, :] - shift[:, None]) % width  # roll: out[j] = in[j - shift]
    src = torch.where(flip[:, None], width - 1 - src, src)
    return x.gather(-1, src[:, None, None, :].expand(x.shape))


def random_flip_shift(x: torch.Tensor, flip_p: float = 0.5, shift: bool = True,
                      generator: torch.Generator | None = None) -> torch.Tensor:
    n, width = x.shape[0], x.shape[-1]
    flips = torch.rand(n, device=x.device, generator=generator) < flip_p
    shifts = (torch.randint(0, width, (n,), device=x.device, generator=generator) if shift
              else torch.zeros(n, dtype=torch.long, device=x.device))
    return flip_and_shift(x, flips, shifts)


# Sim-to-real: what the simulator cannot know about a real sensor and place, varied per scan
# so that a real scan looks like one more sample (domain randomisation, Tobin et al. 2017).
AUGMENT_KEYS = ("depth_scale", "bottom_rows", "top_rows", "intensity_gain", "range_cut", "sector_mix",
                "ray_drop")


def check_augment(spec: dict | None, where: str = "data.augment") -> dict:
    """``data.augment`` (or ``where``, another option of the same form) as a dict of its known
    keys (absent or null: off), each checked."""
    from ..core.errors import ConfigError

    spec = {k: v for k, v in dict(spec or {}).items() if v not in (None, 0, False)}
    unknown = sorted(set(spec) - set(AUGMENT_KEYS))
    if unknown:
        raise ConfigError(f"{where}.{unknown[0]}: no such option ({', '.join(AUGMENT_KEYS)})")
    for key in ("depth_scale", "intensity_gain", "range_cut"):
        if key in spec:
            lo, hi = (float(v) for v in spec[key])
            if not 0 < lo <= hi or (key == "range_cut" and hi > 1):
                raise ConfigError(f"{where}.{key}={spec[key]}: [lo, hi] with 0 < lo <= hi"
                                  + (" <= 1 (of the sensor's maximum range)" if key == "range_cut" else ""))
            spec[key] = (lo, hi)
    for key in ("bottom_rows", "top_rows"):
        if key in spec and int(spec[key]) < 0:
            raise ConfigError(f"{where}.{key}={spec[key]}: a number of rows >= 0")
    if "sector_mix" in spec:
        m = spec["sector_mix"]
        if isinstance(m, bool) or not isinstance(m, (int, float)) or not 0 < m <= 1:
            raise ConfigError(f"{where}.sector_mix={m}: the largest share of the panorama "
                              "taken from another scan, in (0, 1]")
        spec["sector_mix"] = float(m)
    if "ray_drop" in spec:
        r = spec["ray_drop"]
        if isinstance(r, bool) or not isinstance(r, (int, float)) or not 0 < r < 1:
            raise ConfigError(f"{where}.ray_drop={r}: the largest share of a scan's returns "
                              "lost, in (0, 1)")
        spec["ray_drop"] = float(r)
    return spec


def _log_uniform(n: int, lo: float, hi: float, device, generator) -> torch.Tensor:
    import math

    u = torch.rand(n, device=device, generator=generator)
    return torch.exp(math.log(lo) + u * (math.log(hi) - math.log(lo)))


def domain_randomize(x: torch.Tensor, spec: dict, depth: int | None, reflectance: int | None,
                     generator: torch.Generator | None = None) -> torch.Tensor:
    """Per scan of a (N, C, H, W) batch, each option of :func:`check_augment`'s ``spec``:

    - ``depth_scale: [lo, hi]``: the scene's scale, every range times s (log-uniform); a
      range pushed past the maximum returns nothing (0 in every channel), as a real one;
    - ``bottom_rows: k``, ``top_rows: k``: 0..k rows at the bottom (the vehicle's body) or
      the top (a sensor that sees less upwards) return nothing;
    - ``intensity_gain: [lo, hi]``: the reflectance channel times g (log-uniform), clipped at 1;
    - ``range_cut: [lo, hi]``: returns beyond c of the sensor's maximum range are lost
      (log-uniform c; a sensor that sees less far, or far surfaces too dark to return);
    - ``ray_drop: r``: each return lost with probability u, u ~ U(0, r) per scan, at pixels
      drawn independently: real sensors lose returns the simulator keeps (dark, wet, glass
      and glancing surfaces; results/realism/: the indoor car park 2-9 % of every row against
      the simulator's ~1 %), and scattered holes must not name a place.

    ``depth`` and ``reflectance``: their channels in ``x`` (None: not there)."""
    if not spec:
        return x
    n, _, h, _ = x.shape
    dev = x.device
    x = x.clone()
    keep = torch.ones(n, 1, h, x.shape[-1], dtype=torch.bool, device=dev)
    if "depth_scale" in spec and depth is not None:
        s = _log_uniform(n, *spec["depth_scale"], dev, generator).to(x.dtype)
        scaled = x[:, depth] * s[:, None, None]
        keep &= (scaled <= 1.0)[:, None]
        x[:, depth] = scaled
    if "range_cut" in spec and depth is not None:
        c = _log_uniform(n, *spec["range_cut"], dev, generator).to(x.dtype)
        keep &= (x[:, depth] <= c[:, None, None])[:, None]
    rows = torch.arange(h, device=dev)
    if spec.get("bottom_rows"):
        k = torch.randint(0, int(spec["bottom_rows"]) + 1, (n,), device=dev, generator=generator)
        keep &= (rows[None, :] < h - k[:, None])[:, None, :, None]
    if spec.get("top_rows"):
        k = torch.randint(0, int(spec["top_rows"]) + 1, (n,), device=dev, generator=generator)
        keep &= (rows[None, :] >= k[:, None])[:, None, :, None]
    if "ray_drop" in spec:
        u = torch.rand(n, device=dev, generator=generator) * spec["ray_drop"]
        keep &= torch.rand(keep.shape, device=dev, generator=generator) >= u[:, None, None, None]
    if "intensity_gain" in spec and reflectance is not None:
        g = _log_uniform(n, *spec["intensity_gain"], dev, generator).to(x.dtype)
        x[:, reflectance] = (x[:, reflectance] * g[:, None, None]).clamp_max(1.0)
    return x * keep


def sector_mix(x: torch.Tensor, y: torch.Tensor, largest: float, num_classes: int,
               generator: torch.Generator | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """CutMix (Yun et al. 2019) along the azimuth: each scan of a (N, C, H, W) batch takes the
    columns of one circular sector, λ of the panorama (λ ~ U(0, ``largest``), rounded to whole
    columns) at a random place, from another scan of the batch, and its target becomes
    (1 - λ) its own one-hot plus λ the other's. Whole columns keep each range a physical one,
    as a pixel-wise mixup of two depths would not; a place is then what all of its sides say
    together, not one open side (``data.augment.sector_mix``; training batches only)."""
    n, width = x.shape[0], x.shape[-1]
    dev = x.device
    other = torch.randperm(n, device=dev, generator=generator)
    cols = torch.floor(torch.rand(n, device=dev, generator=generator) * largest * width + 0.5).long()
    start = torch.randint(0, width, (n,), device=dev, generator=generator)
    taken = ((torch.arange(width, device=dev)[None, :] - start[:, None]) % width) < cols[:, None]
    mixed = torch.where(taken[:, None, None, :], x[other], x)
    lam = (cols.to(torch.float32) / width)[:, None]
    own = torch.nn.functional.one_hot(y, num_classes).to(torch.float32)
    return mixed, (1 - lam) * own + lam * own[other]
