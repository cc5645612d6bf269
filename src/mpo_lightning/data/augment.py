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
