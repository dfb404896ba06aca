#!/usr/bin/env python3
"""Evaluate an exported smoke model (ONNX) on the held-out split of scripts/make_smoke_dataset.py.

    .venv-train/bin/python scripts/eval_smoke_model.py models/smoke_seg_320.onnx --data data/smoke

Runs the ONNX file itself (ultralytics' predictor and validator on onnxruntime, so the numbers are
those of the shipped file, not of the PyTorch weights) and reports:
- box and mask mAP50 / mAP50-95 (ultralytics' validator) on all held-out frames and on the
  top-down ones alone (the views the detect mode serves);
- mask IoU: per frame, the union of the predicted instance masks (at the camera's 640x480, with the
  thresholds of params/smoke_perception.yaml's segment mode) against the ground-truth dense-smoke
  mask. "pooled" is the total intersection over the total union of all frames; "mean" the mean
  per-frame IoU over frames with smoke in the ground truth; both also per view kind.
Prints a JSON report and writes it to `--json` when given.
"""

import argparse
import json
import os
import sys
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from make_smoke_dataset import write_dataset_yaml  # noqa: E402
from train_smoke_models import offline  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("model", type=Path)
    ap.add_argument("--data", type=Path, default=ROOT / "data" / "smoke")
    ap.add_argument("--imgsz", type=int, default=320)
    ap.add_argument("--conf", type=float, default=0.25, help="segment.confidence of the node")
    ap.add_argument("--iou", type=float, default=0.7, help="segment.iou of the node")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    if not a.model.exists():
        ap.error(f"{a.model}: no such model")
    work = a.data / "eval"
    work.mkdir(parents=True, exist_ok=True)
    offline(a.data.parent / "runs")
    from ultralytics import YOLO

    val = a.data / "val"
    frames = [json.loads(line) for line in open(val / "frames.jsonl")]
    report = {"model": str(a.model), "frames": len(frames), "imgsz": a.imgsz}

    # mAP on all held-out frames and on the top-down ones (a list file is a valid ultralytics split).
    top = work / "val_top_down.txt"
    top.write_text("".join(f"{(val / 'images' / (f['name'] + '.png')).resolve()}\n" for f in frames if f["view"] == "top_down"))
    for key, split in (("all", "val/images"), ("top_down", str(top.resolve()))):
        yaml = write_dataset_yaml(work / f"{key}.yaml", a.data, "train/images", split)
        m = YOLO(str(a.model), task="segment").val(data=str(yaml), imgsz=a.imgsz, batch=1, device="cpu", plots=False,
                                                  project=str(work), name=f"val_{key}", exist_ok=True, verbose=False)
        report[f"map_{key}"] = {"box_map50": m.box.map50, "box_map50_95": m.box.map, "mask_map50": m.seg.map50, "mask_map50_95": m.seg.map}

    model = YOLO(str(a.model), task="segment")
    inter: dict[str, float] = {}
    union: dict[str, float] = {}
    ious: dict[str, list[float]] = {}
    for f in frames:
        img = cv2.imread(str(val / "images" / f"{f['name']}.png"), cv2.IMREAD_COLOR)
        gt = cv2.imread(str(val / "masks" / f"{f['name']}.png"), cv2.IMREAD_GRAYSCALE) > 0
        r = model.predict(img, imgsz=a.imgsz, conf=a.conf, iou=a.iou, retina_masks=True, device="cpu", verbose=False)[0]
        pred = np.zeros_like(gt)
        if r.masks is not None:
            pred = r.masks.data.cpu().numpy().astype(bool).any(axis=0)
            if pred.shape != gt.shape:
                raise SystemExit(f"{f['name']}: predicted mask {pred.shape} vs ground truth {gt.shape}")
        i, u = float((pred & gt).sum()), float((pred | gt).sum())
        for k in ("all", f["view"]):
            inter[k] = inter.get(k, 0.0) + i
            union[k] = union.get(k, 0.0) + u
            if gt.any():
                ious.setdefault(k, []).append(i / u)
    report["mask_iou"] = {k: {"pooled": inter[k] / max(union[k], 1.0), "mean": float(np.mean(ious[k])) if ious.get(k) else None,
                              "frames_with_smoke": len(ious.get(k, []))} for k in sorted(inter)}
    text = json.dumps(report, indent=2)
    print(text)
    if a.json:
        a.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "2")
    sys.exit(main())
