"""torch -> ONNX export of the PDP nets (codegen/onnx_export.py): a real LSTM node, no shape-building
nodes, static float32 shapes, deterministic bytes, and onnxruntime agreeing with torch."""
import numpy as np
import onnx
import pytest
import torch

from codegen import onnx_export
from random_nets import inputs_for, make_net

NETS = [("mlp", "a"), ("mlp", "G"), ("lstm", "a"), ("lstm", "G")]
# onnxruntime vs torch (both float32): measured <= 7.2e-7 on these nets (outputs of order 10);
# the bound is relative to the output scale.
ORT_TORCH_REL = 1e-6


@pytest.fixture(scope="module", params=NETS, ids=lambda p: f"{p[0]}_{p[1]}")
def exported(request):
    arch, which = request.param
    net = make_net(arch, which)
    return net, onnx_export.export(net)


def test_static_float32_io_and_opset(exported):
    net, data = exported
    model = onnx.load_from_string(data)
    assert [o.version for o in model.opset_import if o.domain in ("", "ai.onnx")] == [onnx_export.OPSET]
    (inp,), (out,) = model.graph.input, model.graph.output
    for vi, n in ((inp, net.n_in), (out, net.n_out)):
        tt = vi.type.tensor_type
        assert tt.elem_type == onnx.TensorProto.FLOAT
        assert [d.dim_value for d in tt.shape.dim] == [1, n]
        assert all(d.HasField("dim_value") for d in tt.shape.dim)
    assert onnx_export.check_graph(model) == []
    for init in model.graph.initializer:
        assert init.data_type == onnx.TensorProto.FLOAT, init.name


def test_scaling_is_in_the_graph(exported):
    net, data = exported
    ops = [n.op_type for n in onnx.load_from_string(data).graph.node
           if n.op_type not in ("Identity", "Constant")]
    assert ops[:2] == ["Sub", "Div"] and ops[-2:] == ["Mul", "Add"]


def test_lstm_is_a_real_lstm_node_without_shape_ops(exported):
    net, data = exported
    model = onnx.load_from_string(data)
    ops = [n.op_type for n in model.graph.node]
    assert not set(ops) & {"Shape", "Expand", "Gather", "ConstantOfShape", "Concat"}
    if hasattr(net, "lstm"):
        (lstm,) = [n for n in model.graph.node if n.op_type == "LSTM"]
        at = {a.name: onnx.helper.get_attribute_value(a) for a in lstm.attribute}
        assert at["hidden_size"] == net.lstm.hidden_size
        assert at.get("direction", b"forward") == b"forward"
        inits = {t.name: onnx.numpy_helper.to_array(t) for t in model.graph.initializer}
        # explicit zero initial state held as initializers (possibly through an Identity)
        h0, c0 = lstm.input[5], lstm.input[6]
        idents = {n.output[0]: n.input[0] for n in model.graph.node if n.op_type == "Identity"}
        for name in (h0, c0):
            name = idents.get(name, name)
            assert name in inits and not inits[name].any()
    else:
        assert "LSTM" not in ops and ops.count("Gemm") == len(net.layers)


def test_gate_order_and_single_bias_mapping():
    """The ONNX W/R/B hold the Keras cell's weights in ONNX gate order i, o, f, c, with Rb = 0."""
    net = make_net("lstm", "a")
    model = onnx.load_from_string(onnx_export.export(net))
    (lstm,) = [n for n in model.graph.node if n.op_type == "LSTM"]
    inits = {t.name: onnx.numpy_helper.to_array(t) for t in model.graph.initializer}
    W, R, B = (inits[lstm.input[i]] for i in (1, 2, 3))
    H = net.lstm.hidden_size
    wi = net.lstm.weight_ih.detach().numpy()
    wh = net.lstm.weight_hh.detach().numpy()
    b = net.lstm.bias.detach().numpy()
    order = [0, 3, 1, 2]                       # ONNX i, o, f, c <- torch i, f, g, o
    for dst, src in enumerate(order):
        np.testing.assert_array_equal(W[0, dst * H:(dst + 1) * H], wi[src * H:(src + 1) * H])
        np.testing.assert_array_equal(R[0, dst * H:(dst + 1) * H], wh[src * H:(src + 1) * H])
        np.testing.assert_array_equal(B[0, dst * H:(dst + 1) * H], b[src * H:(src + 1) * H])
    assert not B[0, 4 * H:].any()


def test_onnxruntime_matches_torch(exported):
    net, data = exported
    xs = inputs_for(net, 300)
    err = onnx_export.verify(net, data, xs)
    with torch.no_grad():
        scale = max(1.0, float(net(torch.from_numpy(xs)).abs().max()))
    assert err <= ORT_TORCH_REL * scale, (err, scale)


def test_export_bytes_are_deterministic(exported):
    net, data = exported
    assert onnx_export.export(net) == data
    assert onnx_export.export(make_net(*(("lstm", "a") if hasattr(net, "lstm") else ("mlp", "a")))) \
        == onnx_export.export(make_net(*(("lstm", "a") if hasattr(net, "lstm") else ("mlp", "a"))))


@pytest.mark.parametrize("which", ["a", "G"])
def test_stateful_lstm_graph(which):
    net = make_net("lstm", which)
    data = onnx_export.export(net, stateful=True)
    model = onnx.load_from_string(data)
    assert [i.name for i in model.graph.input] == ["x", "h0", "c0"]
    assert [o.name for o in model.graph.output] == ["y", "h1", "c1"]
    (lstm,) = [n for n in model.graph.node if n.op_type == "LSTM"]
    assert list(lstm.input[5:7]) == ["h0", "c0"] and list(lstm.output[1:3]) == ["h1", "c1"]
    assert onnx_export.check_graph(model) == []
    xs = inputs_for(net, 100)
    err = onnx_export.verify_stateful(net, data, xs)
    assert err <= 1e-5, err
    # the first step from zero state equals the stateless graph
    y_stateless = onnx_export.run_ort(onnx_export.export(net), xs[:1])
    with torch.no_grad():
        y_step, _ = net.step(torch.from_numpy(xs[:1]))
    np.testing.assert_allclose(y_stateless, y_step.numpy(), atol=1e-5)


def test_stateful_mlp_is_rejected():
    with pytest.raises(ValueError, match="stateful"):
        onnx_export.export(make_net("mlp", "a"), stateful=True)
