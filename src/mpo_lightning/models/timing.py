"""Training speed measured here: a bare PyTorch loop over in-memory tensors, the upper bound
of any framework (the bench's reference) and the per-step time ``reproduce`` estimates from."""

from __future__ import annotations

import time


def sync(device: str) -> None:
    import torch

    if device == "cuda":
        torch.cuda.synchronize()


def bare_loop_images_per_s(net, x, y, batch: int, steps: int, bf16: bool,
                           device: str = "cpu", channels_last: bool | str = "auto",
                           warmup: int = 3) -> float:
    """A bare PyTorch training loop over in-memory tensors: the upper bound of any framework.
    Memory layout as the entry point picks it (``perf.channels_last: auto``) unless given;
    ``steps`` timed after ``warmup`` untimed ones."""
    import torch
    import torch.nn.functional as F

    from ..core.hardware import use_channels_last

    layout = (torch.channels_last if use_channels_last(net, channels_last)
              else torch.contiguous_format)
    net, x, y = net.to(device, memory_format=layout), x.to(device), y.to(device)
    opt = torch.optim.SGD(net.parameters(), lr=1e-4, momentum=0.9, weight_decay=5e-4)
    net.train()
    n = len(x)

    def step(i):
        idx = torch.randint(0, n, (batch,), device=device)
        with torch.autocast(device, torch.bfloat16, enabled=bf16):
            loss = F.cross_entropy(net(x[idx].float().contiguous(memory_format=layout)), y[idx])
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    for i in range(warmup):
        step(i)
    sync(device)
    t = time.perf_counter()
    for i in range(steps):
        step(i)
    sync(device)
    return steps * batch / (time.perf_counter() - t)
