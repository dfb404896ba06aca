#!/usr/bin/env python3
"""Golden outputs for smoke_perception's decoding tests (tests/fixtures/goldens/), from Python
onnxruntime and a numpy reference of ultralytics' post-processing (letterbox, non_max_suppression,
scale_boxes, process_mask with upsample=True). For each tiny model of tests/fixtures/models/ and a
test image given by a formula (the Rust test builds the same one), writes `<model>.input.bin` (the
letterboxed input tensor, f32 little endian) and `<model>.json` (kept boxes in image pixels,
scores, classes, and masks at the input size as run-length rows).

    .venv/bin/python scripts/make_perception_goldens.py
"""
import json
from pathlib import Path

import numpy as np
import onnxruntime as ort

ROOT = Path(__file__).resolve().parents[1]
MODELS = ROOT / "tests" / "fixtures" / "models"
OUT = ROOT / "tests" / "fixtures" / "goldens"
IMAGE_W, IMAGE_H = 80, 60
CONF, IOU, MAX_WH = 0.25, 0.45, 7680.0


def test_image():
    """RGB uint8 [H, W, 3]: smooth gradients with a bright square, by formula."""
    y, x = np.mgrid[0:IMAGE_H, 0:IMAGE_W]
    r = (x * 3 + y * 2) % 256
    g = (255 * y) // (IMAGE_H - 1)
    b = np.where((x >= 20) & (x < 44) & (y >= 10) & (y < 34), 250, (x * 5) % 128)
    return np.stack([r, g, b], axis=-1).astype(np.uint8)


def letterbox(img, w, h):
    ih, iw = img.shape[:2]
    gain = min(h / ih, w / iw)
    rw, rh = int(round(iw * gain)), int(round(ih * gain))
    left, top = int(round((w - rw) / 2 - 0.1)), int(round((h - rh) / 2 - 0.1))

    def taps(n_out, n_in):
        s = np.maximum((np.arange(n_out) + 0.5) * (n_in / n_out) - 0.5, 0.0)
        i0 = np.minimum(np.floor(s).astype(int), n_in - 1)
        return i0, np.minimum(i0 + 1, n_in - 1), np.clip(s - i0, 0.0, 1.0)

    x0, x1, fx = taps(rw, iw)
    y0, y1, fy = taps(rh, ih)
    f = img.astype(np.float32)
    top_row = f[y0][:, x0] * (1 - fx)[None, :, None] + f[y0][:, x1] * fx[None, :, None]
    bot_row = f[y1][:, x0] * (1 - fx)[None, :, None] + f[y1][:, x1] * fx[None, :, None]
    resized = np.round(top_row * (1 - fy)[:, None, None] + bot_row * fy[:, None, None])
    canvas = np.full((h, w, 3), 114.0, np.float32)
    canvas[top:top + rh, left:left + rw] = resized
    return (canvas / 255.0).transpose(2, 0, 1)[None].astype(np.float32), gain, left, top


def nms(boxes, scores, classes):
    order = np.argsort(-scores, kind="stable")
    shifted = boxes + classes[:, None] * MAX_WH
    keep = []
    for i in order:
        ok = True
        for k in keep:
            a, b = shifted[i], shifted[k]
            iw = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
            ih = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
            inter = iw * ih
            union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
            if union > 0 and inter / union > IOU:
                ok = False
                break
        if ok:
            keep.append(i)
    return keep


def masks_for(protos, coefs, boxes, w, h):
    nm, mh, mw = protos.shape
    logits = (coefs @ protos.reshape(nm, -1)).reshape(-1, mh, mw)
    m = 1.0 / (1.0 + np.exp(-logits))
    rx, ry = mw / w, mh / h
    cols, rows = np.arange(mw)[None, :], np.arange(mh)[:, None]
    out = []
    for k, b in enumerate(boxes):
        x1, y1, x2, y2 = b[0] * rx, b[1] * ry, b[2] * rx, b[3] * ry
        crop = m[k] * ((cols >= x1) & (cols < x2) & (rows >= y1) & (rows < y2))
        # bilinear, half-pixel centres (F.interpolate align_corners=False)
        sx = np.maximum((np.arange(w) + 0.5) * rx - 0.5, 0.0)
        sy = np.maximum((np.arange(h) + 0.5) * ry - 0.5, 0.0)
        x0 = np.minimum(np.floor(sx).astype(int), mw - 1)
        y0 = np.minimum(np.floor(sy).astype(int), mh - 1)
        x1i, y1i = np.minimum(x0 + 1, mw - 1), np.minimum(y0 + 1, mh - 1)
        wx, wy = sx - x0, sy - y0
        top = crop[y0][:, x0] * (1 - wx) + crop[y0][:, x1i] * wx
        bot = crop[y1i][:, x0] * (1 - wx) + crop[y1i][:, x1i] * wx
        out.append((top * (1 - wy)[:, None] + bot * wy[:, None]) > 0.5)
    return out


def rle(mask):
    """Per row: [start, length, start, length, ...] of true runs."""
    rows = []
    for r in mask:
        runs, x = [], 0
        while x < len(r):
            if r[x]:
                s = x
                while x < len(r) and r[x]:
                    x += 1
                runs += [s, x - s]
            else:
                x += 1
        rows.append(runs)
    return rows


def main():
    OUT.mkdir(parents=True, exist_ok=True)
    img = test_image()
    for name in ["tiny_det", "tiny_seg", "tiny_det_96x64"]:
        sess = ort.InferenceSession(str(MODELS / f"{name}.onnx"), providers=["CPUExecutionProvider"])
        _, _, h, w = sess.get_inputs()[0].shape
        x, gain, left, top = letterbox(img, w, h)
        outs = sess.run(None, {sess.get_inputs()[0].name: x})
        p = outs[0][0].T  # [N, rows]
        nm = outs[1].shape[1] if len(outs) > 1 else 0
        nc = p.shape[1] - 4 - nm
        scores, classes = p[:, 4:4 + nc].max(1), p[:, 4:4 + nc].argmax(1)
        sel = scores > CONF
        xywh = p[sel, :4]
        boxes = np.stack([xywh[:, 0] - xywh[:, 2] / 2, xywh[:, 1] - xywh[:, 3] / 2,
                          xywh[:, 0] + xywh[:, 2] / 2, xywh[:, 1] + xywh[:, 3] / 2], 1)
        keep = nms(boxes, scores[sel], classes[sel])
        kb, ks, kc = boxes[keep], scores[sel][keep], classes[sel][keep]
        img_boxes = kb.copy()
        img_boxes[:, [0, 2]] = np.clip((img_boxes[:, [0, 2]] - left) / gain, 0, IMAGE_W)
        img_boxes[:, [1, 3]] = np.clip((img_boxes[:, [1, 3]] - top) / gain, 0, IMAGE_H)
        golden = {"model": name, "image": [IMAGE_W, IMAGE_H], "input": [w, h], "confidence": CONF, "iou": IOU,
                  "detections": [{"box_image": [float(v) for v in b], "score": float(s), "class": int(c)}
                                 for b, s, c in zip(img_boxes, ks, kc)]}
        if nm:
            coefs = p[sel, 4 + nc:][keep]
            golden["masks"] = [rle(m) for m in masks_for(outs[1][0], coefs, kb, w, h)]
        (OUT / f"{name}.input.bin").write_bytes(x.astype("<f4").tobytes())
        (OUT / f"{name}.json").write_text(json.dumps(golden, indent=None) + "\n")
        print(f"{name}: {len(keep)} detections")


if __name__ == "__main__":
    main()
