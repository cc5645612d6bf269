import pytest
import torch

from mpo_lightning.core.errors import ConfigError
from mpo_lightning.models import count_parameters, create, list_models
from mpo_lightning.models.zoo.layers import HCConv2d


def test_vgg_parameter_count_matches_paper_arithmetic():
    # convs (3x3, BN without bias) + BN + fc1 (6144 -> 128, BN) + fc2: about 10.0 M
    convs = [(1, 64), (64, 128), (128, 256), (256, 256), (256, 512), (512, 512), (512, 512),
             (512, 512)]
    expected = sum(9 * i * o + 2 * o for i, o in convs) + 512 * 12 * 128 + 2 * 128 + 128 * 6 + 6
    n = count_parameters(create("vgg", in_channels=1))
    assert n == expected and 9.9e6 < n < 10.1e6


def test_layer_names_follow_the_paper():
    names = dict(create("vgg").named_modules())
    for layer in ["features.conv1", "features.pool1", "features.conv3_2", "features.conv5_2",
                  "features.pool5", "fc1", "drop", "fc2"]:
        assert layer in names


@pytest.mark.parametrize("name", list_models(trainable_from_scratch=True))
@pytest.mark.parametrize("channels", [1, 2])
def test_output_shape(name, channels):
    if "fusion" in name and channels == 1:
        pytest.skip("fusion models take both modalities")
    net = create(name, in_channels=channels, width=0.125).eval()
    assert net(torch.rand(3, channels, 32, 384)).shape == (3, 6)


def test_hcc_commutes_with_circular_shift():
    torch.manual_seed(0)
    conv = HCConv2d(2, 4, 3)
    x = torch.rand(2, 2, 8, 40)
    for s in (1, 7, 39):
        torch.testing.assert_close(conv(torch.roll(x, s, -1)), torch.roll(conv(x), s, -1))


def test_vgg_hcc_rwmp_is_shift_invariant_and_vgg_is_not():
    torch.manual_seed(0)
    x = torch.rand(2, 1, 32, 384)
    inv = create("vgg_hcc_rwmp", width=0.25).eval()
    plain = create("vgg", width=0.25).eval()
    with torch.no_grad():
        for s in (32, 96, 352):
            torch.testing.assert_close(inv(torch.roll(x, s, -1)), inv(x), rtol=1e-4, atol=1e-5)
        assert not torch.allclose(plain(torch.roll(x, 96, -1)), plain(x), atol=1e-4)


def test_row_pool_max_and_mean_stays_shift_invariant_and_sees_how_much_of_a_row():
    torch.manual_seed(0)
    net = create("vgg_hcc_rwmp", width=0.25, row_pool="max+mean").eval()
    assert net.fc1[0].in_features == 2 * create("vgg_hcc_rwmp", width=0.25).fc1[0].in_features
    x = torch.rand(2, 1, 32, 384)
    with torch.no_grad():
        for s in (32, 96, 352):
            torch.testing.assert_close(net(torch.roll(x, s, -1)), net(x), rtol=1e-4, atol=1e-5)
    # one feature lit in one column, or in every column: the same maximum, another mean
    pool = net.rwmp_layer
    one, every = torch.zeros(1, 1, 1, 12), torch.ones(1, 1, 1, 12)
    one[..., 3] = 1
    torch.testing.assert_close(pool(one)[0, :, 0, 0], torch.tensor([1.0, 1 / 12]))
    torch.testing.assert_close(pool(every)[0, :, 0, 0], torch.tensor([1.0, 1.0]))
    with pytest.raises(ConfigError, match="model.row_pool=mean"):
        create("vgg_hcc_rwmp", row_pool="mean")
    with pytest.raises(ConfigError, match="model.row_pool=max.mean: .*only with row-wise max pooling"):
        create("vgg_hcc", row_pool="max+mean")


def test_resnet20_is_the_cifar_resnet():
    net = create("resnet20")
    assert 0.26e6 < count_parameters(net) < 0.28e6  # He et al.: 0.27 M
    convs = [m for m in net.modules() if isinstance(m, torch.nn.Conv2d)]
    assert len(convs) == 19  # + fc = 20 weighted layers
    hcc = create("resnet20", hcc=True, width=0.5).eval()
    x = torch.rand(1, 1, 32, 384)
    with torch.no_grad():  # global average pooling + circular convs: invariant to 4-px shifts
        torch.testing.assert_close(hcc(torch.roll(x, 4, -1)), hcc(x), rtol=1e-4, atol=1e-5)


def test_unknown_model_names_choices():
    with pytest.raises(ConfigError, match="vgg19.*vgg_hcc"):
        create("vgg19")


@pytest.mark.parametrize("name", list_models(trainable_from_scratch=True))
def test_inference_model_folds_batch_norm_and_keeps_the_outputs(name):
    from mpo_lightning.models.inference import forward, prepare_for_inference

    torch.manual_seed(0)
    channels = 2 if "fusion" in name else 1
    net = create(name, in_channels=channels, width=0.25)
    for m in net.modules():  # trained-looking statistics, so that folding them matters
        if isinstance(m, torch.nn.modules.batchnorm._BatchNorm):
            m.running_mean.uniform_(-1, 1)
            m.running_var.uniform_(0.5, 2)
            m.weight.data.uniform_(0.5, 1.5)
            m.bias.data.uniform_(-0.5, 0.5)
    net.eval()
    x = torch.rand(4, channels, 32, 384)
    with torch.no_grad():
        ref = net(x)
    fast = prepare_for_inference(net)
    if name.startswith(("vgg", "resnet")):  # in Sequentials or convK -> bnK: every BN is folded
        assert not any(isinstance(m, torch.nn.BatchNorm2d) for m in fast.modules())
    if name.startswith("vgg"):
        from mpo_lightning.models.inference import MaxPool2x2ReLU

        moved = [m for m in fast.modules() if isinstance(m, MaxPool2x2ReLU)]
        assert len(moved) == 5  # every pool's ReLU behind it, with the outputs held below
        y = torch.randn(2, 3, 5, 7)  # odd sizes: max_pool2d's floor
        torch.testing.assert_close(moved[0](y.clone()), torch.relu(torch.nn.functional.max_pool2d(y, 2)))
    torch.testing.assert_close(forward(fast, x), ref, rtol=1e-4, atol=1e-4)
    bf16 = forward(prepare_for_inference(net, torch.bfloat16), x)
    assert bf16.dtype == torch.float32 and (bf16 - ref).abs().max() < 0.05 * ref.abs().max() + 0.05


def test_inference_precision_names_the_argument():
    from mpo_lightning.models.inference import inference_dtype

    assert inference_dtype("32") == torch.float32 and inference_dtype("bf16") == torch.bfloat16
    with pytest.raises(ConfigError, match="precision=fp64"):
        inference_dtype("fp64")
