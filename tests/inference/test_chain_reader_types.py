"""The chain reader reads only the float tensors the chain uses (issue 21): an integer tensor
elsewhere in the graph (the ensemble's σ branch reshapes by an int64 shape) is no obstacle, one
in the chain itself is refused by name."""
import numpy as np
import onnx
import pytest
from onnx import TensorProto, helper, numpy_helper

from grainheat.services.inference.network import NetworkError, read_chain
from grainheat.services.inference.registry import state_model_path


def _model(path, weight_dtype=np.float32, with_int_branch=True):
    """x [batch, 2] → MatMul(W) → Tanh → MatMul(V) → y [batch, 2]; optionally a second output
    that reshapes the hidden layer by an int64 shape (as a torch-exported σ branch does)."""
    rng = np.random.default_rng(0)
    w = numpy_helper.from_array(rng.normal(size=(2, 3)).astype(weight_dtype), "W")
    v = numpy_helper.from_array(rng.normal(size=(3, 2)).astype(np.float32), "V")
    nodes = [helper.make_node("MatMul", ["x", "W"], ["h0"]),
             helper.make_node("Tanh", ["h0"], ["h"]),
             helper.make_node("MatMul", ["h", "V"], ["y"])]
    inits, outputs = [w, v], [helper.make_tensor_value_info("y", TensorProto.FLOAT,
                                                            ["batch", 2])]
    if with_int_branch:
        inits.append(numpy_helper.from_array(np.array([-1, 3], dtype=np.int64), "shape"))
        nodes.append(helper.make_node("Reshape", ["h", "shape"], ["sd"]))
        outputs.append(helper.make_tensor_value_info("sd", TensorProto.FLOAT, ["batch", 3]))
    graph = helper.make_graph(nodes, "g", [helper.make_tensor_value_info(
        "x", TensorProto.FLOAT, ["batch", 2])], outputs, inits)
    onnx.save(helper.make_model(graph), str(path))
    return w, v


def test_an_integer_tensor_off_the_chain_is_ignored(tmp_path):
    w, v = _model(tmp_path / "m.onnx")
    chain = read_chain(tmp_path / "m.onnx", "x")
    x = np.array([[0.1, -0.2], [0.3, 0.4]])
    expected = np.tanh(x @ numpy_helper.to_array(w)) @ numpy_helper.to_array(v)
    np.testing.assert_allclose(chain(x), expected, rtol=1e-6)


def test_an_integer_weight_in_the_chain_is_refused_by_name(tmp_path):
    _model(tmp_path / "m.onnx", weight_dtype=np.int64, with_int_branch=False)
    with pytest.raises(NetworkError, match="tensor 'W' is of data type 7, not float"):
        read_chain(tmp_path / "m.onnx", "x")


def test_the_shipped_state_model_loads_with_its_proof():
    pytest.importorskip("onnxruntime")
    from grainheat.services.inference.surrogate import Surrogate

    model = Surrogate(state_model_path())
    assert model.proof.bound > 0  # a lower bound of K̃ over the whole validity region
