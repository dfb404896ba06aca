#!/usr/bin/env python3
"""Generate the smoke perception dataset: simulator frames with YOLO segmentation labels.

    .venv-train/bin/python scripts/make_smoke_dataset.py --out data/smoke --train 3000 --val 400

Runs the simulator's renderer (`cargo run --release -p plume_sim --example smoke_dataset`, see
that file for the plumes, views and looks it draws) once for the training split and once, with
another seed, for the held-out validation split, then converts each ground-truth mask into a YOLO
segmentation label: one instance of class 0 (`smoke`) per 8-connected region of at least
`--min-area` pixels, its outer contour as a polygon in normalised coordinates (holes are filled,
as ultralytics does when it rasterises a polygon). A frame without smoke gets an empty label file
(a negative). Training images are stored at `--size` (the models' input is 320, so 320x240 loses
nothing and loads fast); validation images and all masks stay at the camera's 640x480, so that the
evaluation (scripts/eval_smoke_model.py) sees the frames the node sees.

Layout (ultralytics' "images/labels" convention), plus `smoke.yaml` describing it:
    OUT/{train,val}/images/NNNNNN.png, OUT/{train,val}/labels/NNNNNN.txt,
    OUT/{train,val}/masks/NNNNNN.png, OUT/{train,val}/frames.jsonl
Needs numpy and opencv-python (requirements-train.txt).
"""

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def polygons(mask: np.ndarray, min_area: int, epsilon_px: float) -> list[np.ndarray]:
    """Outer contours (N x 2 float, pixels) of the 8-connected regions of `mask` with at least `min_area` pixels."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats((mask > 0).astype(np.uint8), connectivity=8)
    out = []
    for i in range(1, n):
        if stats[i, cv2.CC_STAT_AREA] < min_area:
            continue
        region = (labels == i).astype(np.uint8)
        contours, _ = cv2.findContours(region, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        c = max(contours, key=cv2.contourArea)
        c = cv2.approxPolyDP(c, epsilon_px, True).reshape(-1, 2).astype(np.float64)
        if len(c) >= 3:
            out.append(c)
    return out


def label_lines(mask: np.ndarray, min_area: int, epsilon_px: float) -> list[str]:
    h, w = mask.shape
    lines = []
    for c in polygons(mask, min_area, epsilon_px):
        # Pixel centres: a contour point at column x covers [x, x + 1), so it sits at (x + 0.5) / w.
        xy = np.column_stack([(c[:, 0] + 0.5) / w, (c[:, 1] + 0.5) / h]).clip(0.0, 1.0)
        lines.append("0 " + " ".join(f"{v:.5f}" for v in xy.reshape(-1)))
    return lines


def write_dataset_yaml(path: Path, root: Path, train: str, val: str) -> Path:
    """An ultralytics dataset description at `path`: splits `train` and `val` (folders of images or
    list files, relative to `root`), one class `smoke`."""
    path.write_text(f"path: {root.resolve()}\ntrain: {train}\nval: {val}\nnames:\n  0: smoke\n")
    return path


def render(split_dir: Path, count: int, seed: int) -> None:
    cmd = ["cargo", "run", "--quiet", "--release", "-p", "plume_sim", "--example", "smoke_dataset", "--", str(split_dir / "raw"), str(count), str(seed)]
    print("+", " ".join(cmd), flush=True)
    subprocess.run(cmd, cwd=ROOT, check=True)


def convert(split_dir: Path, size: tuple[int, int] | None, min_area: int, epsilon_px: float) -> dict:
    raw = split_dir / "raw"
    for sub in ("images", "labels", "masks"):
        (split_dir / sub).mkdir(parents=True, exist_ok=True)
    counts = {"frames": 0, "negatives": 0, "instances": 0}
    views: dict[str, int] = {}
    with open(raw / "frames.jsonl") as f:
        frames = [json.loads(line) for line in f]
    for fr in frames:
        name = fr["name"]
        img = cv2.imread(str(raw / "images" / f"{name}.png"), cv2.IMREAD_COLOR)
        mask = cv2.imread(str(raw / "masks" / f"{name}.png"), cv2.IMREAD_GRAYSCALE)
        if img is None or mask is None:
            raise SystemExit(f"{raw}: frame {name} is missing its image or mask")
        lines = label_lines(mask, min_area, epsilon_px)
        if size is not None:
            img = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
        cv2.imwrite(str(split_dir / "images" / f"{name}.png"), img)
        shutil.move(str(raw / "masks" / f"{name}.png"), split_dir / "masks" / f"{name}.png")
        (split_dir / "labels" / f"{name}.txt").write_text("".join(line + "\n" for line in lines))
        counts["frames"] += 1
        counts["instances"] += len(lines)
        counts["negatives"] += not lines
        views[fr["view"]] = views.get(fr["view"], 0) + 1
    shutil.move(str(raw / "frames.jsonl"), split_dir / "frames.jsonl")
    shutil.rmtree(raw)
    counts["views"] = views
    return counts


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=ROOT / "data" / "smoke")
    ap.add_argument("--train", type=int, default=3000, help="training frames")
    ap.add_argument("--val", type=int, default=400, help="held-out validation frames (other plumes, looks and views)")
    ap.add_argument("--seed", type=int, default=1, help="training seed; validation uses seed + 1000")
    ap.add_argument("--size", default="320x240", help="stored size WxH of the training images (default 320x240)")
    ap.add_argument("--min-area", type=int, default=100, help="smallest labelled region, pixels of the 640x480 mask")
    ap.add_argument("--epsilon", type=float, default=1.0, help="polygon simplification tolerance, pixels")
    a = ap.parse_args()
    try:
        w, h = (int(v) for v in a.size.lower().split("x"))
    except ValueError:
        ap.error(f"--size must be WxH, got {a.size!r}")
    summary = {}
    for split, count, seed in (("train", a.train, a.seed), ("val", a.val, a.seed + 1000)):
        d = a.out / split
        if d.exists():
            shutil.rmtree(d)
        render(d, count, seed)
        summary[split] = convert(d, (w, h) if split == "train" else None, a.min_area, a.epsilon)
        summary[split]["seed"] = seed
        print(split, summary[split], flush=True)
    write_dataset_yaml(a.out / "smoke.yaml", a.out, "train/images", "val/images")
    (a.out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
