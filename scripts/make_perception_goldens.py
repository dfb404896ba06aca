#!/usr/bin/env python3
"""Golden outputs for smoke_perception's decoding tests (tests/fixtures/goldens/), made with
onnxruntime and ultralytics' own pre- and post-processing: `LetterBox` (auto=False, the model's
fixed input size), `ops.non_max_suppression`, `ops.process_mask(..., upsample=True)` and
`ops.scale_boxes`.

    .venv-train/bin/python scripts/make_perception_goldens.py

Cases:
- the tiny YOLOv8-layout models of tests/fixtures/models/ (scripts/make_test_models.py) on a test
  image given by a formula (the Rust test builds the same one); the letterboxed input is stored
  as `<case>.input.bin` (f32 little endian, NCHW);
- the shipped models of models/ on camera frames of the held-out set (tests/fixtures/frames/,
  copied from data/smoke/val by `--frames` when they are to change); the letterboxed input is
  stored as `<case>.input.png` (ultralytics' uint8 letterbox, exact and small).
Each `<case>.json` holds the model path, image and input sizes, thresholds, the kept boxes in
image pixels, scores, classes, and (segmentation) each mask at the input size as run-length rows.
Needs requirements-train.txt (torch, ultralytics) — run where training runs, never in CI.
"""
import argparse
import json
import os
import shutil
from pathlib import Path

import cv2
import numpy as np
import onnxruntime as ort

os.environ.setdefault("YOLO_OFFLINE", "1")
os.environ.setdefault("YOLO_AUTOINSTALL", "0")
import torch  # noqa: E402
from ultralytics.data.augment import LetterBox  # noqa: E402
from ultralytics.utils import nms, ops  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "tests" / "fixtures"
OUT = FIXTURES / "goldens"
IMAGE_W, IMAGE_H = 80, 60

# (case, model path relative to the repository, image: "formula" or a frame file, confidence, iou)
CASES = [
    ("tiny_det", "tests/fixtures/models/tiny_det.onnx", "formula", 0.25, 0.45),
    ("tiny_seg", "tests/fixtures/models/tiny_seg.onnx", "formula", 0.25, 0.45),
    ("tiny_det_96x64", "tests/fixtures/models/tiny_det_96x64.onnx", "formula", 0.25, 0.45),
    ("smoke_seg_320x256_inside", "models/smoke_seg_320x256.onnx", "tests/fixtures/frames/inside.png", 0.25, 0.7),
    ("smoke_seg_320x256_top_down", "models/smoke_seg_320x256.onnx", "tests/fixtures/frames/top_down.png", 0.4, 0.45),
    ("smoke_seg_320_inside", "models/smoke_seg_320.onnx", "tests/fixtures/frames/inside.png", 0.25, 0.7),
]


def test_image():
    """RGB uint8 [H, W, 3]: smooth gradients with a bright square, by formula."""
    y, x = np.mgrid[0:IMAGE_H, 0:IMAGE_W]
    r = (x * 3 + y * 2) % 256
    g = (255 * y) // (IMAGE_H - 1)
    b = np.where((x >= 20) & (x < 44) & (y >= 10) & (y < 34), 250, (x * 5) % 128)
    return np.stack([r, g, b], axis=-1).astype(np.uint8)


def rle(mask):
    """Per row: [start, length, start, length, ...] of true runs."""
    rows = []
    for r in mask:
        d = np.diff(np.concatenate([[0], r.astype(np.int8), [0]]))
        starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
        rows.append([int(v) for pair in zip(starts, ends - starts) for v in pair])
    return rows


def golden(case, model_path, image, conf, iou):
    sess = ort.InferenceSession(str(ROOT / model_path), providers=["CPUExecutionProvider"])
    _, _, h, w = sess.get_inputs()[0].shape
    if image == "formula":
        rgb = test_image()
    else:
        bgr = cv2.imread(str(ROOT / image), cv2.IMREAD_COLOR)
        if bgr is None:
            raise SystemExit(f"{image}: cannot read it (make the frames with --frames)")
        rgb = bgr[:, :, ::-1]
    ih, iw = rgb.shape[:2]
    # LetterBox works on BGR like cv2; the channels are only moved, so RGB in gives RGB out.
    boxed = LetterBox(new_shape=(h, w), auto=False, scale_fill=False, scaleup=True, center=True)(image=np.ascontiguousarray(rgb))
    x = (boxed.astype(np.float32) / 255.0).transpose(2, 0, 1)[None]
    outs = sess.run(None, {sess.get_inputs()[0].name: x})
    pred = torch.from_numpy(outs[0])
    nm = outs[1].shape[1] if len(outs) > 1 else 0
    nc = pred.shape[1] - 4 - nm
    det = nms.non_max_suppression(pred, conf_thres=conf, iou_thres=iou, nc=nc, max_det=300)[0]
    boxes_in = det[:, :4].clone()
    img_boxes = ops.scale_boxes((h, w), det[:, :4].clone(), (ih, iw))
    g = {"model": model_path, "image_file": image, "image": [iw, ih], "input": [w, h], "confidence": conf, "iou": iou,
         "detections": [{"box_image": [float(v) for v in b], "score": float(s), "class": int(c)}
                        for b, s, c in zip(img_boxes, det[:, 4], det[:, 5])]}
    if nm:
        masks = ops.process_mask(torch.from_numpy(outs[1][0]), det[:, 6:], boxes_in, (h, w), upsample=True)
        g["masks"] = [rle(m.numpy() > 0) for m in masks]
    if image == "formula":
        (OUT / f"{case}.input.bin").write_bytes(x.astype("<f4").tobytes())
    else:
        cv2.imwrite(str(OUT / f"{case}.input.png"), boxed[:, :, ::-1])
    (OUT / f"{case}.json").write_text(json.dumps(g, indent=None) + "\n")
    print(f"{case}: {len(det)} detections")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", nargs=2, metavar=("INSIDE", "TOP_DOWN"),
                    help="copy these held-out frames (data/smoke/val/images/NNNNNN.png) to tests/fixtures/frames first")
    a = ap.parse_args()
    if a.frames:
        (FIXTURES / "frames").mkdir(exist_ok=True)
        for src, name in zip(a.frames, ("inside", "top_down")):
            shutil.copyfile(src, FIXTURES / "frames" / f"{name}.png")
    OUT.mkdir(parents=True, exist_ok=True)
    for case in CASES:
        golden(*case)


if __name__ == "__main__":
    main()
