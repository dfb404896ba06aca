#!/usr/bin/env python3
"""INT8 static quantisation of an exported smoke model, with the head kept in float.

    .venv-train/bin/python scripts/quantize_smoke_model.py models/smoke_seg_320x256.onnx \
        models/smoke_seg_320x256_int8.onnx --data data/smoke

onnxruntime.quantization.quantize_static in QDQ format: weights int8 per channel, activations
uint8 calibrated (`--method`: MinMax or Percentile) on `--calibration` training frames
letterboxed exactly as the node does (ultralytics' LetterBox to the model's input size). Every node
of the detection/segmentation head (`/model.22/`: box and class branches, mask coefficients,
prototypes, DFL, the output concatenation) stays in float, so boxes, scores and mask logits are
computed at full precision; `--keep-float /model.N/` keeps more layers in float. Evaluate the
result with scripts/eval_smoke_model.py before shipping it, choosing among variants on a selection
split (another seed), not on the held-out set that is reported.
"""
import argparse
import sys
from pathlib import Path

import cv2
import numpy as np
import onnx
from onnxruntime.quantization import CalibrationDataReader, CalibrationMethod, QuantFormat, QuantType, quantize_static
from onnxruntime.quantization.shape_inference import quant_pre_process

ROOT = Path(__file__).resolve().parent.parent
HEAD = "/model.22/"


class Frames(CalibrationDataReader):
    def __init__(self, files, input_name, w, h):
        from ultralytics.data.augment import LetterBox

        self.box = LetterBox(new_shape=(h, w), auto=False)
        self.files, self.name = list(files), input_name

    def get_next(self):
        if not self.files:
            return None
        bgr = cv2.imread(str(self.files.pop()), cv2.IMREAD_COLOR)
        rgb = self.box(image=np.ascontiguousarray(bgr[:, :, ::-1]))
        return {self.name: (rgb.astype(np.float32) / 255.0).transpose(2, 0, 1)[None]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--data", type=Path, default=ROOT / "data" / "smoke")
    ap.add_argument("--calibration", type=int, default=200, help="training frames to calibrate on")
    ap.add_argument("--method", choices=["minmax", "percentile"], default="minmax",
                    help="activation range calibration")
    ap.add_argument("--keep-float", action="append", default=[], metavar="PREFIX",
                    help="node-name prefix kept in float besides the head (repeatable), e.g. /model.0/")
    a = ap.parse_args()
    m = onnx.load(str(a.model))
    inp = m.graph.input[0]
    _, _, h, w = (d.dim_value for d in inp.type.tensor_type.shape.dim)
    float_nodes = [n.name for n in m.graph.node if n.name.startswith(HEAD)]
    if not float_nodes:
        sys.exit(f"{a.model}: no {HEAD} nodes — not an ultralytics YOLOv8 export?")
    for prefix in a.keep_float:
        kept = [n.name for n in m.graph.node if n.name.startswith(prefix)]
        if not kept:
            sys.exit(f"--keep-float {prefix}: no node of {a.model} has that prefix")
        float_nodes += kept
    files = sorted((a.data / "train" / "images").glob("*.png"))
    if not files:
        sys.exit(f"{a.data}/train/images: no frames (scripts/make_smoke_dataset.py)")
    step = max(1, len(files) // a.calibration)
    pre = a.out.with_suffix(".pre.onnx")
    quant_pre_process(str(a.model), str(pre))
    quantize_static(str(pre), str(a.out), Frames(files[::step][: a.calibration], inp.name, w, h),
                    quant_format=QuantFormat.QDQ, per_channel=True, weight_type=QuantType.QInt8,
                    activation_type=QuantType.QUInt8, nodes_to_exclude=float_nodes,
                    calibrate_method={"minmax": CalibrationMethod.MinMax, "percentile": CalibrationMethod.Percentile}[a.method])
    pre.unlink()
    print(f"{a.out}: {a.out.stat().st_size / 1e6:.1f} MB, {len(float_nodes)} nodes kept in float")
    return 0


if __name__ == "__main__":
    sys.exit(main())
