"""The int8 recipe (deploy.quantize): which layers stay fp32 in the graph it writes, and the
per-layer error it reports."""

from pathlib import Path

import numpy as np
import onnx
import pytest

from mpo_lightning.core.errors import ConfigError
from mpo_lightning.deploy.onnx import export
from mpo_lightning.deploy.quantize import Recipe, fp32_nodes, layer_errors, quantize_int8
from mpo_lightning.models.inference import load_model
from tests.helpers import FIXTURES

FIXTURE = FIXTURES / "vgg_w0.0625_e9bf703.ckpt"


@pytest.fixture(scope="module")
def fp32(tmp_path_factory):
    net, hp = load_model(FIXTURE)
    path = tmp_path_factory.mktemp("q") / "m.onnx"
    export(net, hp, path, check=False)
    return path


def _calib(n=8):
    return np.random.default_rng(0).random((n, 1, 32, 384), np.float32)


def _producers(path: Path) -> tuple[list, dict]:
    graph = onnx.load(str(path)).graph
    return list(graph.node), {o: n.op_type for n in graph.node for o in n.output}


def test_fp32_nodes_name_the_first_convolution_the_classifier_and_the_softmax(fp32):
    nodes, _ = _producers(fp32)
    convs = [n.name for n in nodes if n.op_type == "Conv"]
    softmax = [n.name for n in nodes if n.op_type == "Softmax"]
    assert fp32_nodes(fp32, ()) == softmax  # the softmax is never int8
    keep = fp32_nodes(fp32, ("conv1", "conv2", "classifier"))
    assert keep[len(softmax):len(softmax) + 2] == convs[:2]
    last_linear = [n.name for n in nodes if n.op_type in ("Gemm", "MatMul")][-1]
    assert keep[-1] == last_linear
    with pytest.raises(ConfigError, match=rf"fp32 layer 'conv99': classifier or conv1..conv{len(convs)}"):
        fp32_nodes(fp32, ("conv99",))


@pytest.mark.parametrize("layers", [(), ("conv1", "classifier")])
def test_the_recipe_leaves_its_layers_unquantized_and_the_probabilities_fp32(fp32, tmp_path, layers):
    out = tmp_path / "m8.onnx"
    quantize_int8(fp32, out, _calib(), recipe=Recipe(fp32_layers=layers))
    nodes, made_by = _producers(out)
    first_conv = next(n for n in nodes if n.op_type == "Conv")
    last_linear = [n for n in nodes if n.op_type in ("Gemm", "MatMul")][-1]
    softmax = next(n for n in nodes if n.op_type == "Softmax")
    # an fp32 layer holds fp32 weights; an int8 one dequantizes int8 ones
    for node, name in ((first_conv, "conv1"), (last_linear, "classifier")):
        assert (made_by.get(node.input[1]) == "DequantizeLinear") is (name not in layers), name
    # the panorama reaches an fp32 first convolution as it is, not rounded to uint8
    assert (made_by.get(first_conv.input[0]) == "DequantizeLinear") is ("conv1" not in layers)
    # the logits reach the softmax in fp32 from an fp32 classifier, and nothing rounds its output
    assert (made_by.get(softmax.input[0]) == "DequantizeLinear") is ("classifier" not in layers)
    assert softmax.output[0] == "probabilities"
    # the rest is int8: every other convolution reads dequantized int8
    assert all(made_by.get(n.input[0]) == "DequantizeLinear" for n in nodes
               if n.op_type == "Conv" and n is not first_conv)


def test_layer_errors_follow_the_graph_and_grow_with_coarser_weights(fp32, tmp_path):
    x = _calib(16)
    fine, coarse = tmp_path / "fine.onnx", tmp_path / "coarse.onnx"
    quantize_int8(fp32, fine, x, recipe=Recipe())
    quantize_int8(fp32, coarse, x, recipe=Recipe(reduce_range=True))  # 7-bit weights
    got, worse = layer_errors(fp32, fine, x[:4]), layer_errors(fp32, coarse, x[:4])
    order = [o for n in onnx.load(str(fp32)).graph.node for o in n.output]
    assert [e["tensor"] for e in got] == [e["tensor"] for e in worse]
    assert len(got) > 10 and all(np.isfinite(e["sqnr_db"]) and e["sqnr_db"] > 10 for e in got)
    positions = [order.index(e["tensor"]) for e in got if e["tensor"] in order]
    assert positions == sorted(positions)
    # one bit less of every weight: less signal over noise at the logits
    assert worse[-1]["sqnr_db"] < got[-1]["sqnr_db"]


def test_equalized_channels_compute_the_same_function_with_evener_ranges(fp32, tmp_path):
    import onnxruntime as ort
    from onnxruntime.quantization.shape_inference import quant_pre_process

    from mpo_lightning.deploy.quantize import equalize_channels

    x = _calib(16)
    pre, eq = tmp_path / "pre.onnx", tmp_path / "eq.onnx"
    quant_pre_process(str(fp32), str(pre))
    nodes, _ = _producers(pre)
    convs = [n for n in nodes if n.op_type == "Conv"]
    assert equalize_channels(pre, eq, x, 0.5) == len(convs) - 1  # plain VGG: every pair of convs
    relu = next(n for n in nodes if n.op_type == "Relu").output[0]  # conv1's, rescaled for conv2

    def run(path):
        model = onnx.load(str(path))
        model.graph.output.extend([onnx.ValueInfoProto(name=relu)])
        return ort.InferenceSession(model.SerializeToString()).run(None, {"panorama": x})

    (p0, a0), (p1, a1) = run(pre), run(eq)
    np.testing.assert_allclose(p1, p0, atol=1e-5)  # the same probabilities
    spread = [np.ptp(np.log(a.max(axis=(0, 2, 3)) + 1e-9)) for a in (a0, a1)]
    assert spread[1] < spread[0]  # the channels' ranges closer to one another


def test_an_equalized_model_is_measured_against_the_graph_it_was_made_from(fp32, tmp_path):
    x = _calib(16)
    int8, reference = tmp_path / "eq8.onnx", tmp_path / "eq32.onnx"
    quantize_int8(fp32, int8, x, recipe=Recipe(equalize=0.5), prepared=reference)
    right = {e["tensor"]: e["sqnr_db"] for e in layer_errors(reference, int8, x[:4])}
    wrong = {e["tensor"]: e["sqnr_db"] for e in layer_errors(fp32, int8, x[:4])}
    relu = next(n for n in _producers(reference)[0] if n.op_type == "Relu").output[0]
    # conv1's output is rescaled per channel: against the unequalized graph it looks like noise
    assert right[relu] > 20 and right[relu] > wrong[relu] + 10
    # the logits are the same function either way
    logits = [e["tensor"] for e in layer_errors(reference, int8, x[:4])][-1]
    assert abs(right[logits] - wrong[logits]) < 1.0
