#!/usr/bin/env python3
"""Tiny ONNX models in the ultralytics YOLOv8 export layout, for smoke_perception's tests
(tests/fixtures/models/). Deterministic: fixed weights from a seeded generator, opset 17.

- tiny_det.onnx: images [1, 3, 64, 64] -> output0 [1, 5, 64] (cx, cy, w, h in input px, 1 class
  score after a sigmoid), one candidate per 8x8 cell: the box centre is the cell centre moved by
  the cell's mean colour, the score a function of it.
- tiny_seg.onnx: as tiny_det plus 32 mask coefficients per candidate -> output0 [1, 37, 64], and
  prototypes output1 [1, 32, 16, 16] from the image at quarter resolution.
- tiny_det_96x64.onnx: tiny_det at another input size (W 96, H 64), as a user's own model would be.
- not_yolo.onnx: images [1, 3, 64, 64] -> [1, 12288] (a flattened image: not a YOLOv8 export).
- tiny_policy.onnx: the PPO policy's interface (scripts/train_ppo.py export) at a small size:
  obs uint8 [N, 2, 16, 16] -> logits, probs float32 [N, 7]. It steers toward the smoke of the
  newest frame: smoke left of centre makes "left" the most probable action, right of centre
  "right", none at all "none" (the controller's tests over DDS switch to it).

    .venv/bin/pip install -r requirements-train.txt
    .venv/bin/python scripts/make_test_models.py
"""
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

OUT = Path(__file__).resolve().parents[1] / "tests" / "fixtures" / "models"
CELL = 8  # output stride of the candidates
NM = 32   # mask coefficients


def const(name, array):
    return numpy_helper.from_array(np.asarray(array, dtype=np.float32), name)


def model(name, w, h, seg):
    rng = np.random.default_rng(7)
    gw, gh = w // CELL, h // CELL
    n = gw * gh
    grid = np.zeros((1, 4, gh, gw), np.float32)
    for i in range(gh):
        for j in range(gw):
            grid[0, :, i, j] = [(j + 0.5) * CELL, (i + 0.5) * CELL, 12.0, 12.0]
    inits = [
        const("grid", grid),
        const("box_w", rng.normal(0, 1, (4, 3, 1, 1))), const("box_b", np.zeros(4)),
        const("four", np.array(4.0)),
        const("score_w", rng.normal(0, 3, (1, 3, 1, 1))), const("score_b", np.array([-0.5])),
        numpy_helper.from_array(np.array([1, 4 + 1 + (NM if seg else 0), n], np.int64), "shape0"),
    ]
    nodes = [
        helper.make_node("AveragePool", ["images"], ["pooled"], kernel_shape=[CELL, CELL], strides=[CELL, CELL]),
        helper.make_node("Conv", ["pooled", "box_w", "box_b"], ["box_raw"]),
        helper.make_node("Mul", ["box_raw", "four"], ["box_off"]),
        helper.make_node("Add", ["grid", "box_off"], ["box"]),
        helper.make_node("Conv", ["pooled", "score_w", "score_b"], ["score_raw"]),
        helper.make_node("Sigmoid", ["score_raw"], ["score"]),
    ]
    parts = ["box", "score"]
    outputs = [helper.make_tensor_value_info("output0", TensorProto.FLOAT, [1, 4 + 1 + (NM if seg else 0), n])]
    if seg:
        inits += [const("coef_w", rng.normal(0, 1, (NM, 3, 1, 1))), const("coef_b", rng.normal(0, 0.5, NM)),
                  const("proto_w", rng.normal(0, 1, (NM, 3, 1, 1))), const("proto_b", rng.normal(0, 0.5, NM))]
        nodes += [
            helper.make_node("Conv", ["pooled", "coef_w", "coef_b"], ["coef"]),
            helper.make_node("AveragePool", ["images"], ["quarter"], kernel_shape=[4, 4], strides=[4, 4]),
            helper.make_node("Conv", ["quarter", "proto_w", "proto_b"], ["output1"]),
        ]
        parts.append("coef")
        outputs.append(helper.make_tensor_value_info("output1", TensorProto.FLOAT, [1, NM, h // 4, w // 4]))
    nodes += [helper.make_node("Concat", parts, ["cat"], axis=1), helper.make_node("Reshape", ["cat", "shape0"], ["output0"])]
    graph = helper.make_graph(nodes, name, [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, h, w])], outputs, inits)
    m = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="plumetrack make_test_models.py")
    m.ir_version = 8
    onnx.checker.check_model(m)
    return m


def not_yolo():
    shape = numpy_helper.from_array(np.array([1, 3 * 64 * 64], np.int64), "shape")
    graph = helper.make_graph([helper.make_node("Reshape", ["images", "shape"], ["flat"])], "not_yolo",
                              [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, 64, 64])],
                              [helper.make_tensor_value_info("flat", TensorProto.FLOAT, [1, 3 * 64 * 64])], [shape])
    m = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="plumetrack make_test_models.py")
    m.ir_version = 8
    onnx.checker.check_model(m)
    return m


def tiny_policy(stack=2, side=16):
    """Logits: a linear map of the newest frame's pixels (0..1): each smoke pixel left of centre adds
    to "left" (3) and takes from "right" (4), right of centre the other way round, and "none" (0) has
    a bias that wins when there is no smoke."""
    n_act, npx = 7, stack * side * side
    w = np.zeros((npx, n_act), np.float32)
    newest = (stack - 1) * side * side
    for y in range(side):
        for x in range(side):
            k = 1.0 if x < side // 2 else -1.0
            w[newest + y * side + x, 3] = 0.1 * k
            w[newest + y * side + x, 4] = -0.1 * k
    b = np.zeros(n_act, np.float32)
    b[0] = 0.5
    inits = [const("w", w), const("b", b), const("scale", np.array(1.0 / 255.0)),
             numpy_helper.from_array(np.array([-1, npx], np.int64), "flat_shape")]
    nodes = [
        helper.make_node("Cast", ["obs"], ["obs_f"], to=TensorProto.FLOAT),
        helper.make_node("Mul", ["obs_f", "scale"], ["x"]),
        helper.make_node("Reshape", ["x", "flat_shape"], ["flat"]),
        helper.make_node("MatMul", ["flat", "w"], ["mm"]),
        helper.make_node("Add", ["mm", "b"], ["logits"]),
        helper.make_node("Softmax", ["logits"], ["probs"], axis=-1),
    ]
    graph = helper.make_graph(nodes, "tiny_policy", [helper.make_tensor_value_info("obs", TensorProto.UINT8, ["n", stack, side, side])],
                              [helper.make_tensor_value_info("logits", TensorProto.FLOAT, ["n", n_act]),
                               helper.make_tensor_value_info("probs", TensorProto.FLOAT, ["n", n_act])], inits)
    m = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="plumetrack make_test_models.py")
    m.ir_version = 8
    onnx.checker.check_model(m)
    return m


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    for name, m in [("tiny_det", model("tiny_det", 64, 64, False)), ("tiny_seg", model("tiny_seg", 64, 64, True)),
                    ("tiny_det_96x64", model("tiny_det_96x64", 96, 64, False)), ("not_yolo", not_yolo()),
                    ("tiny_policy", tiny_policy())]:
        path = OUT / f"{name}.onnx"
        onnx.save(m, path)
        print(f"{path.relative_to(OUT.parents[2])}: {path.stat().st_size} bytes")


if __name__ == "__main__":
    main()
