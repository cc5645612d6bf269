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


def test_sector_mix_takes_one_sector_from_another_scan_in_place_and_mixes_the_target():
    from mpo_lightning.data.augment import sector_mix

    n, width = 12, 384
    scan = torch.arange(n, dtype=torch.float32)[:, None, None, None]
    x = (scan * 1000 + torch.arange(width, dtype=torch.float32)).expand(n, 2, 4, width).clone()
    y = torch.arange(n) % 6
    mixed, target = sector_mix(x, y, 0.5, 6, torch.Generator().manual_seed(3))
    assert mixed.shape == x.shape and target.shape == (n, 6)
    torch.testing.assert_close(target.sum(1), torch.ones(n))
    source = (mixed[:, 0, 0] // 1000).long()  # (N, W): which scan each column came from
    torch.testing.assert_close(mixed % 1000, x % 1000)  # every column stays at its own azimuth
    assert torch.equal(mixed[:, 1], mixed[:, 0]) and (mixed == mixed[:, :, :1]).all()  # whole columns
    widths = []
    for i in range(n):
        taken = source[i] != i
        k = int(taken.sum())
        widths.append(k)
        if k:
            j = int(source[i][taken][0])
            assert (source[i][taken] == j).all()  # one other scan
            # one circular run of columns: where the taken mask switches on, it does so once
            assert int((taken & ~taken.roll(1)).sum()) == 1
            lam = k / width
            expected = torch.zeros(6)
            expected[y[i]] += 1 - lam
            expected[y[j]] += lam
            torch.testing.assert_close(target[i], expected)
        else:  # its own sector, or none: its own one-hot
            assert target[i, y[i]] == 1
    assert max(widths) <= width // 2 + 1 and len(set(widths)) > 3  # U(0, 0.5) of the panorama


def test_sector_mix_is_checked_and_named_in_the_config():
    import pytest

    from mpo_lightning.core.errors import ConfigError
    from mpo_lightning.data.augment import check_augment

    assert check_augment({"sector_mix": 0.5}) == {"sector_mix": 0.5}
    assert check_augment({"sector_mix": None}) == {}
    for bad in (1.5, -0.2, "half", True):
        with pytest.raises(ConfigError, match="data.augment.sector_mix"):
            check_augment({"sector_mix": bad})
