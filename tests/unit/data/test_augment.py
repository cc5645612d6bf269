import torch

from mpo_lightning.data.augment import flip_and_shift, random_flip_shift


def test_batched_equals_per_sample_reference():
    g = torch.Generator().manual_seed(0)
    x = torch.rand(16, 2, 4, 384, generator=g)
    flip = torch.rand(16, generator=g) < 0.5
    shift = torch.randint(0, 384, (16,), generator=g)
    ref = torch.stack([torch.roll(torch.flip(xi, [-1]) if f else xi, int(s), dims=-1)
                       for xi, f, s in zip(x, flip, shift)])
    torch.testing.assert_close(flip_and_shift(x, flip, shift), ref, rtol=0, atol=0)


def test_random_draws_are_seeded_and_vary():
    x = torch.arange(384.0).repeat(8, 1, 2, 1)
    a = random_flip_shift(x, generator=torch.Generator().manual_seed(1))
    b = random_flip_shift(x, generator=torch.Generator().manual_seed(1))
    torch.testing.assert_close(a, b)
    assert len({int(v) for v in a[:, 0, 0, 0]}) > 1  # different shifts across the batch
    # every output row is a permutation of the input row: nothing invented, nothing lost
    torch.testing.assert_close(a.sort(-1).values, x)
