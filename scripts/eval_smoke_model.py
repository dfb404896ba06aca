#!/usr/bin/env python3
"""Evaluate an exported smoke model (ONNX) on the held-out split of scripts/make_smoke_dataset.py.

    .venv-train/bin/python scripts/eval_smoke_model.py models/smoke_seg_320.onnx --data data/smoke

`--data` may be given more than once: the validation splits of all the datasets are scored as one
(pooled over all their frames), e.g. a selection split made of two generated sets of other seeds.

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
import tempfile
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
    ap.add_argument("--data", type=Path, action="append",
                    help="dataset folder (its val split is scored); repeat to pool several (default data/smoke)")
    ap.add_argument("--imgsz", type=int, default=320)
    ap.add_argument("--conf", type=float, default=0.25, help="segment.confidence of the node")
    ap.add_argument("--iou", type=float, default=0.7, help="segment.iou of the node")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    if not a.model.exists():
        ap.error(f"{a.model}: no such model")
    datasets = a.data or [ROOT / "data" / "smoke"]
    for d in datasets:
        if not (d / "val" / "frames.jsonl").exists():
            ap.error(f"{d}: no val/frames.jsonl (not a dataset of scripts/make_smoke_dataset.py)")
    (datasets[0] / "eval").mkdir(parents=True, exist_ok=True)
    offline(datasets[0].parent / "runs")
    from ultralytics import YOLO

    # (split folder, frame record) of every frame, in dataset order.
    frames = [(d / "val", json.loads(line)) for d in datasets for line in open(d / "val" / "frames.jsonl")]
    report = {"model": str(a.model), "data": [str(d) for d in datasets], "frames": len(frames), "imgsz": a.imgsz}

    # mAP on all the frames and on the top-down ones (a list file is a valid ultralytics split), in a
    # folder of this run's own (split lists, validator output), so that evaluations side by side do not mix.
    with tempfile.TemporaryDirectory(prefix=f"{a.model.stem}-", dir=datasets[0] / "eval") as tmp:
        work = Path(tmp)
        for key, views in (("all", None), ("top_down", {"top_down"})):
            split = work / f"val_{key}.txt"
            split.write_text("".join(f"{(val / 'images' / (f['name'] + '.png')).resolve()}\n" for val, f in frames
                                     if views is None or f["view"] in views))
            yaml = write_dataset_yaml(work / f"{key}.yaml", datasets[0], "train/images", str(split.resolve()))
            m = YOLO(str(a.model), task="segment").val(data=str(yaml), imgsz=a.imgsz, batch=1, device="cpu", plots=False,
                                                      project=str(work), name=f"val_{key}", exist_ok=True, verbose=False)
            report[f"map_{key}"] = {"box_map50": m.box.map50, "box_map50_95": m.box.map, "mask_map50": m.seg.map50, "mask_map50_95": m.seg.map}

    model = YOLO(str(a.model), task="segment")
    inter: dict[str, float] = {}
    union: dict[str, float] = {}
    ious: dict[str, list[float]] = {}
    for val, f in frames:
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
