#!/usr/bin/env python3
"""Train, validate and export plumetrack's smoke segmentation model (YOLOv8n-seg), fully offline.

    .venv-train/bin/python scripts/train_smoke_models.py --data data/smoke/smoke.yaml --epochs 40

Trains ultralytics YOLOv8n-seg from scratch (`yolov8n-seg.yaml`: no pretrained weights, which
would have to come from a model hub), or on from earlier weights (`--weights`, e.g.
models/smoke_seg.pt), on the dataset of scripts/make_smoke_dataset.py at 320 input,
on the CPU, then exports the best weights to ONNX (opset 17, static shape, simplified) for
smoke_perception, at 320x256 (WxH) and 320x320 by default (`--export`).

ultralytics runs with no network: YOLO_OFFLINE=1 (no online checks or downloads), YOLO_AUTOINSTALL=0
(no pip installs), its settings in `<project>/ultralytics-config` (YOLO_CONFIG_DIR) where
matplotlib's bundled DejaVu Sans stands in for the Arial fonts it would otherwise download for
its plots.

ultralytics scores every epoch on the dataset's val split and keeps the best as best.pt; with
`--val DATASET` it scores a separate selection split instead, so that the held-out frames the
model card reports on are never looked at during training.

Writes `<project>/<name>/` (ultralytics' run: weights, results.csv, args.yaml) and
`<project>/export/smoke_seg_<size>.onnx`, and prints the validation metrics.
"""

import argparse
import json
import os
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))
from make_smoke_dataset import write_dataset_yaml  # noqa: E402


def offline(project: Path) -> None:
    """Point ultralytics at a local settings dir with local fonts, before it is imported."""
    cfg = project / "ultralytics-config"
    cfg.mkdir(parents=True, exist_ok=True)
    os.environ["YOLO_OFFLINE"] = "1"
    os.environ["YOLO_AUTOINSTALL"] = "0"
    os.environ["YOLO_CONFIG_DIR"] = str(cfg)
    import matplotlib

    font = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"
    for name in ("Arial.ttf", "Arial.Unicode.ttf"):
        if not (cfg / name).exists():
            shutil.copyfile(font, cfg / name)


def training_list(ap: argparse.ArgumentParser, roots: list[Path], repeat: list[str]) -> tuple[str, str]:
    """A training list beside the first dataset of `roots` that lists the training frames of all of
    them, each frame of the view kinds named in `repeat` K times; returns its file name and a tag.

    ultralytics takes a text file of image paths as a split and keeps repeated lines, so a frame
    listed twice is drawn twice an epoch (each time with its own augmentation)."""
    counts = {}
    for r in repeat:
        view, _, k = r.partition("=")
        if not k.isdigit() or int(k) < 1:
            ap.error(f"--repeat wants VIEW=K with K a whole number ≥ 1, got {r!r}")
        counts[view] = int(k)
    lines, distinct, views = [], 0, set()
    for root in roots:
        jsonl = root / "train" / "frames.jsonl"
        if not jsonl.exists():
            ap.error(f"{root}: no training split there (train/frames.jsonl); make it with scripts/make_smoke_dataset.py")
        frames = [json.loads(line) for line in open(jsonl)]
        if not frames:
            ap.error(f"{root}: its training split has no frames")
        images = (root / "train" / "images").resolve()
        lines += [f"{images / (f['name'] + '.png')}\n" for f in frames for _ in range(counts.get(f["view"], 1))]
        distinct += len(frames)
        views |= {f["view"] for f in frames}
    unknown = set(counts) - views
    if unknown:
        ap.error(f"--repeat: no training frames of view kind(s) {sorted(unknown)}")
    tag = "_".join([f"{v}{k}" for v, k in sorted(counts.items())] + [f"and-{r.resolve().name}" for r in roots[1:]])
    (roots[0] / f"train_{tag}.txt").write_text("".join(lines))
    print(f"training split: {len(lines)} frames an epoch ({distinct} distinct)", flush=True)
    return f"train_{tag}.txt", tag


def training_yaml(ap: argparse.ArgumentParser, data: Path, extra: list[Path], repeat: list[str], val: Path | None) -> Path:
    """The dataset yaml to train on: `data` itself, or one beside it with the training frames of the
    `extra` datasets added (`--extra-train`), some repeated (`--repeat`), and/or another dataset's
    held-out split to validate on (`--val`)."""
    if not extra and not repeat and val is None:
        return data
    root = data.parent
    train, tags = "train/images", []
    if extra or repeat:
        train, tag = training_list(ap, [root, *extra], repeat)
        tags.append(tag)
    val_images = "val/images"
    if val is not None:
        images = val / "val" / "images"
        if not images.is_dir():
            ap.error(f"--val {val}: no val/images there; make it with scripts/make_smoke_dataset.py --train 0")
        val_images = str(images.resolve())
        tags.append(f"val-{val.resolve().name}")
    out = write_dataset_yaml(root / f"smoke_{'_'.join(tags)}.yaml", root, train, val_images)
    print(f"training on {out} (validating on {val_images})", flush=True)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=ROOT / "data" / "smoke" / "smoke.yaml")
    ap.add_argument("--project", type=Path, default=ROOT / "data" / "runs")
    ap.add_argument("--epochs", type=int, default=40)
    ap.add_argument("--hours", type=float, default=0.0,
                    help="train for this long instead of --epochs (ultralytics fits the epochs and the schedule to it)")
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--close-mosaic", type=int, default=3, help="last epochs trained without mosaic")
    ap.add_argument("--imgsz", type=int, default=320)
    ap.add_argument("--workers", type=int, default=2, help="dataloader worker processes")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--name", default="seg", help="run name: the run is written to <project>/<name>")
    ap.add_argument("--fraction", type=float, default=1.0, help="fraction of the training set to use")
    ap.add_argument("--export", nargs="*", default=["320x256", "320"],
                    help="ONNX input sizes to export, WxH or a side (default: 320x256, which holds a 4:3 frame "
                         "letterboxed to 320 wide as ultralytics' own rectangular inference does, and square 320)")
    ap.add_argument("--nbs", type=int, default=16,
                    help="nominal batch size: ultralytics accumulates gradients up to it (its default 64 means one "
                         "optimizer step per 64 images — few steps for a short CPU run)")
    ap.add_argument("--mosaic", type=float, default=1.0,
                    help="probability of a mosaic sample (ultralytics' default 1.0); 0 trains on whole frames only")
    ap.add_argument("--optimizer", default="auto", help="ultralytics optimizer: auto (AdamW lr 0.002 for short runs), AdamW, SGD, ...")
    ap.add_argument("--lr0", type=float, default=0.01, help="initial learning rate; used only with an explicit --optimizer")
    ap.add_argument("--warmup-epochs", type=float, default=1.0)
    ap.add_argument("--weights", type=Path, help="start from these weights (a .pt of an earlier run) instead of from scratch")
    ap.add_argument("--save-period", type=int, default=-1, help="also keep the weights of every Nth epoch (weights/epochN.pt)")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="any other ultralytics training setting, e.g. hsv_v=0 (its augmentations: hsv_h, hsv_s, hsv_v, "
                         "translate, scale, fliplr, ...); a number where it parses as one; repeatable")
    ap.add_argument("--ema-decay", type=float,
                    help="keep the averaged weights (ultralytics' EMA, what best.pt and epochN.pt hold) with this decay "
                         "per step from the first step, e.g. 0.995 (about the last 200 steps); by default the decay ramps "
                         "up over thousands of steps from zero, so a run of a few epochs barely averages at all")
    ap.add_argument("--export-only", type=Path, help="skip training: export these weights (best.pt)")
    ap.add_argument("--repeat", action="append", default=[], metavar="VIEW=K",
                    help="train on each frame of this view kind K times an epoch (e.g. inside=2: the views from inside "
                         "the plume, the hardest masks, weigh double); repeatable")
    ap.add_argument("--extra-train", type=Path, action="append", default=[], metavar="DATASET",
                    help="also train on this dataset's training split (a folder of scripts/make_smoke_dataset.py, "
                         "rendered with another --seed); repeatable")
    ap.add_argument("--val", type=Path, metavar="DATASET",
                    help="validate on this dataset's val split (a folder of scripts/make_smoke_dataset.py, e.g. a "
                         "selection split) instead of --data's: what ultralytics scores every epoch and picks best.pt "
                         "by, so that --data's held-out frames stay unseen until the final evaluation")
    a = ap.parse_args()
    if a.ema_decay is not None and not 0.0 <= a.ema_decay < 1.0:
        ap.error(f"--ema-decay must be in [0, 1), got {a.ema_decay}")
    if not a.data.exists():
        ap.error(f"{a.data}: no dataset there; make it with scripts/make_smoke_dataset.py")
    a.data = training_yaml(ap, a.data, a.extra_train, a.repeat, a.val)
    extra = {}
    for kv in a.set:
        key, eq, value = kv.partition("=")
        if not eq or not key:
            ap.error(f"--set wants KEY=VALUE, got {kv!r}")
        try:
            extra[key] = float(value) if any(c in value for c in ".eE") else int(value)
        except ValueError:
            extra[key] = value
    project = a.project.resolve()
    offline(project)
    from ultralytics import YOLO

    if a.export_only:
        best = a.export_only
    else:
        model = YOLO(str(a.weights) if a.weights else "yolov8n-seg.yaml", task="segment")
        settings = dict(
            data=str(a.data.resolve()), imgsz=a.imgsz, epochs=a.epochs, batch=a.batch, workers=a.workers,
            device="cpu", pretrained=bool(a.weights), amp=False, nbs=a.nbs, plots=False, seed=a.seed, deterministic=True,
            project=str(project), name=a.name, exist_ok=True, fraction=a.fraction, cache="ram",
            close_mosaic=a.close_mosaic, mosaic=a.mosaic, optimizer=a.optimizer, lr0=a.lr0, patience=0, verbose=True,
            warmup_epochs=a.warmup_epochs, save_period=a.save_period,
            **({"time": a.hours} if a.hours > 0 else {}),
        )
        if a.ema_decay is not None:
            def constant_ema_decay(trainer, d=a.ema_decay):
                trainer.ema.decay = lambda _updates: d
            model.add_callback("on_pretrain_routine_end", constant_ema_decay)
        model.train(**{**settings, **extra})
        best = project / a.name / "weights" / "best.pt"
    model = YOLO(str(best), task="segment")
    metrics = model.val(data=str(a.data.resolve()), imgsz=a.imgsz, batch=a.batch, device="cpu", plots=False,
                        project=str(project), name="val", exist_ok=True)
    print(f"validation: box mAP50 {metrics.box.map50:.4f} mAP50-95 {metrics.box.map:.4f}; "
          f"mask mAP50 {metrics.seg.map50:.4f} mAP50-95 {metrics.seg.map:.4f}")
    out = project / "export"
    out.mkdir(exist_ok=True)
    for size in a.export:
        w, _, h = size.partition("x")
        imgsz = [int(h), int(w)] if h else int(w)
        f = model.export(format="onnx", imgsz=imgsz, opset=17, simplify=True, dynamic=False, device="cpu")
        target = out / f"smoke_seg_{size}.onnx"
        shutil.move(f, target)
        print("exported", target)
    return 0


if __name__ == "__main__":
    sys.exit(main())
