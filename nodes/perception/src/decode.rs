//! Decoding of ultralytics YOLOv8 ONNX exports (`ultralytics.utils.ops.non_max_suppression`,
//! `process_mask`, `crop_mask`):
//!
//! | output | shape | rows |
//! |---|---|---|
//! | detection `output0` | `[1, 4 + nc, N]` | box centre x, y, width, height (input px), then nc class scores (already sigmoid) |
//! | segmentation `output0` | `[1, 4 + nc + nm, N]` | as detection, then nm (32) mask coefficients |
//! | segmentation `output1` | `[1, nm, H/4, W/4]` | mask prototypes |
//!
//! A candidate's score is its best class score (`multi_label=False`); candidates above
//! `confidence` are sorted by score, suppressed per class (IoU > `iou`, torchvision semantics) and
//! cut to `max_detections`. Masks: `sigmoid(coefficients · prototypes)` at prototype resolution,
//! zeroed outside the box (scaled to prototype pixels), bilinearly upsampled to the input size
//! (half-pixel centres, as `F.interpolate(..., align_corners=False)`), thresholded at 0.5.
use crate::letterbox::Letterbox;

/// Ultralytics' class offset for per-class NMS (`max_wh`): boxes of different classes never
/// overlap once shifted by class × this.
const MAX_WH: f32 = 7680.0;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DecodeError {
    #[error("model output has shape {0:?}: expected [1, 4 + classes (+ 32 mask coefficients), N], as an ultralytics YOLOv8 export")]
    OutputShape(Vec<usize>),
    #[error("mask prototypes have shape {0:?}: expected [1, coefficients, H/4, W/4]")]
    ProtoShape(Vec<usize>),
    #[error("output holds {got} values, its shape says {expected}")]
    Length { got: usize, expected: usize },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecodeParams {
    /// Minimum class score (the paper: 0.4 detection, 0.25 segmentation).
    pub confidence: f32,
    /// NMS IoU threshold (the paper: 0.45 detection, 0.7 segmentation).
    pub iou: f32,
    pub max_detections: usize,
}

impl Default for DecodeParams {
    fn default() -> Self {
        DecodeParams { confidence: 0.25, iou: 0.7, max_detections: 300 }
    }
}

/// One kept detection.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// x1, y1, x2, y2 in model input pixels.
    pub box_input: [f32; 4],
    pub score: f32,
    pub class: usize,
    /// Mask coefficients (segmentation models; empty for detection).
    pub coefficients: Vec<f32>,
}

impl Detection {
    /// The box in original image pixels.
    pub fn box_image(&self, lb: &Letterbox) -> [f32; 4] {
        lb.box_to_image(self.box_input)
    }
}

/// Layout of a model's outputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OutputLayout {
    pub classes: usize,
    pub coefficients: usize,
    pub anchors: usize,
}

impl OutputLayout {
    /// From `output0`'s shape and, for segmentation, the prototypes' shape.
    pub fn new(output0: &[usize], protos: Option<&[usize]>) -> Result<OutputLayout, DecodeError> {
        let bad = || DecodeError::OutputShape(output0.to_vec());
        let [1, rows, anchors] = *output0 else { return Err(bad()) };
        let coefficients = match protos {
            Some(p) => match *p {
                [1, nm, h, w] if nm > 0 && h > 0 && w > 0 => nm,
                _ => return Err(DecodeError::ProtoShape(p.to_vec())),
            },
            None => 0,
        };
        if anchors == 0 || rows < 5 + coefficients {
            return Err(bad());
        }
        Ok(OutputLayout { classes: rows - 4 - coefficients, coefficients, anchors })
    }
}

fn iou(a: &[f32; 4], b: &[f32; 4]) -> f32 {
    let iw = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let ih = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = iw * ih;
    let union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter;
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

/// Candidates of `output0` (row-major `[rows, anchors]`), filtered, suppressed, best first.
pub fn decode(output0: &[f32], layout: OutputLayout, p: DecodeParams) -> Result<Vec<Detection>, DecodeError> {
    let rows = 4 + layout.classes + layout.coefficients;
    let n = layout.anchors;
    if output0.len() != rows * n {
        return Err(DecodeError::Length { got: output0.len(), expected: rows * n });
    }
    let at = |r: usize, i: usize| output0[r * n + i];
    let mut cands: Vec<Detection> = Vec::new();
    for i in 0..n {
        let (mut class, mut score) = (0, f32::NEG_INFINITY);
        for c in 0..layout.classes {
            let s = at(4 + c, i);
            if s > score {
                (class, score) = (c, s);
            }
        }
        // NaN scores are dropped, as non-finite boxes are
        if score.is_nan() || score <= p.confidence {
            continue;
        }
        let (cx, cy, w, h) = (at(0, i), at(1, i), at(2, i), at(3, i));
        if ![cx, cy, w, h].iter().all(|v| v.is_finite()) {
            continue;
        }
        let coefficients = (0..layout.coefficients).map(|k| at(4 + layout.classes + k, i)).collect();
        cands.push(Detection { box_input: [cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0], score, class, coefficients });
    }
    cands.sort_by(|a, b| b.score.total_cmp(&a.score));
    let mut keep: Vec<Detection> = Vec::new();
    let shifted = |d: &Detection| {
        let o = d.class as f32 * MAX_WH;
        [d.box_input[0] + o, d.box_input[1] + o, d.box_input[2] + o, d.box_input[3] + o]
    };
    for c in cands {
        if keep.len() >= p.max_detections {
            break;
        }
        let sc = shifted(&c);
        if keep.iter().all(|k| iou(&shifted(k), &sc) <= p.iou) {
            keep.push(c);
        }
    }
    Ok(keep)
}

/// A binary mask at the model input size, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Mask {
    pub width: usize,
    pub height: usize,
    pub data: Vec<bool>,
}

impl Mask {
    pub fn count(&self) -> usize {
        self.data.iter().filter(|&&v| v).count()
    }

    /// The part over the image (padding removed), resized to `w` x `h` by nearest neighbour —
    /// `scale_image`'s crop, for a binary mask.
    pub fn to_image(&self, lb: &Letterbox, w: usize, h: usize) -> Mask {
        let xs: Vec<usize> = (0..w).map(|x| self.source_x(lb, x, w)).collect();
        let mut data = vec![false; w * h];
        for y in 0..h {
            let row = &self.data[self.source_y(lb, y, h) * self.width..][..self.width];
            for (d, &sx) in data[y * w..(y + 1) * w].iter_mut().zip(&xs) {
                *d = row[sx];
            }
        }
        Mask { width: w, height: h, data }
    }

    /// The pixel count of `to_image(lb, w, h)` without making it: each input pixel counts as
    /// many image pixels as sample it.
    pub fn image_area(&self, lb: &Letterbox, w: usize, h: usize) -> usize {
        let mut per_x = vec![0usize; self.width];
        for x in 0..w {
            per_x[self.source_x(lb, x, w)] += 1;
        }
        let mut per_y = vec![0usize; self.height];
        for y in 0..h {
            per_y[self.source_y(lb, y, h)] += 1;
        }
        let mut area = 0;
        for (y, &ny) in per_y.iter().enumerate().filter(|(_, &n)| n > 0) {
            let row = &self.data[y * self.width..][..self.width];
            area += ny * row.iter().zip(&per_x).filter(|(&on, _)| on).map(|(_, &nx)| nx).sum::<usize>();
        }
        area
    }

    fn source_x(&self, lb: &Letterbox, x: usize, w: usize) -> usize {
        (lb.pad_left + ((x as f64 + 0.5) * lb.resized_w as f64 / w as f64) as usize).min(self.width - 1)
    }

    fn source_y(&self, lb: &Letterbox, y: usize, h: usize) -> usize {
        (lb.pad_top + ((y as f64 + 0.5) * lb.resized_h as f64 / h as f64) as usize).min(self.height - 1)
    }
}

/// The mask of `d` from the prototypes (`[nm, mh, mw]` row-major) at the input size, as
/// ultralytics' `process_mask(..., upsample=True)` makes it: the mask logits (coefficients ×
/// prototypes) upsampled bilinearly to the input size (`F.interpolate`, half-pixel centres), > 0
/// (sigmoid > 0.5), then cropped to the box at input resolution. Only the proto pixels under the
/// box are computed.
pub fn mask(d: &Detection, protos: &[f32], proto_shape: [usize; 3], input_w: usize, input_h: usize) -> Result<Mask, DecodeError> {
    let [nm, mh, mw] = proto_shape;
    if nm != d.coefficients.len() || protos.len() != nm * mh * mw {
        return Err(DecodeError::ProtoShape(vec![1, nm, mh, mw]));
    }
    let mut data = vec![false; input_w * input_h];
    // crop_mask keeps the pixels whose index c satisfies x1 <= c < x2 (and likewise for rows)
    let range = |lo: f32, hi: f32, n: usize| {
        let a = lo.max(0.0).ceil() as usize;
        let b = if hi <= 0.0 { 0 } else { (hi.ceil() as usize).min(n) };
        (a.min(n), b)
    };
    let (xa, xb) = range(d.box_input[0], d.box_input[2], input_w);
    let (ya, yb) = range(d.box_input[1], d.box_input[3], input_h);
    if xa >= xb || ya >= yb {
        return Ok(Mask { width: input_w, height: input_h, data });
    }
    let taps = |dst: usize, scale: f32, n: usize| {
        let s = ((dst as f32 + 0.5) * scale - 0.5).max(0.0);
        let i0 = (s.floor() as usize).min(n - 1);
        (i0, (i0 + 1).min(n - 1), s - i0 as f32)
    };
    let (rx, ry) = (mw as f32 / input_w as f32, mh as f32 / input_h as f32);
    let xs: Vec<_> = (xa..xb).map(|x| taps(x, rx, mw)).collect();
    let ys: Vec<_> = (ya..yb).map(|y| taps(y, ry, mh)).collect();
    // the proto window the taps read
    let (px0, px1) = (xs[0].0, xs[xs.len() - 1].1 + 1);
    let (py0, py1) = (ys[0].0, ys[ys.len() - 1].1 + 1);
    let ww = px1 - px0;
    let plane = mh * mw;
    let mut logits = vec![0.0f32; ww * (py1 - py0)];
    for py in py0..py1 {
        for px in px0..px1 {
            let i = py * mw + px;
            logits[(py - py0) * ww + (px - px0)] = d.coefficients.iter().enumerate().map(|(k, c)| c * protos[k * plane + i]).sum();
        }
    }
    let at = |x: usize, y: usize| logits[(y - py0) * ww + (x - px0)];
    for (y, &(y0, y1, wy)) in (ya..yb).zip(&ys) {
        for (x, &(x0, x1, wx)) in (xa..xb).zip(&xs) {
            let top = at(x0, y0) * (1.0 - wx) + at(x1, y0) * wx;
            let bot = at(x0, y1) * (1.0 - wx) + at(x1, y1) * wx;
            data[y * input_w + x] = top * (1.0 - wy) + bot * wy > 0.0;
        }
    }
    Ok(Mask { width: input_w, height: input_h, data })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `[rows, n]` row-major from per-anchor rows.
    fn output(anchors: &[Vec<f32>]) -> Vec<f32> {
        let rows = anchors[0].len();
        (0..rows).flat_map(|r| anchors.iter().map(move |a| a[r])).collect()
    }

    #[test]
    fn layouts() {
        let det = OutputLayout::new(&[1, 5, 2100], None).unwrap();
        assert_eq!((det.classes, det.coefficients, det.anchors), (1, 0, 2100));
        let seg = OutputLayout::new(&[1, 37, 2100], Some(&[1, 32, 80, 80])).unwrap();
        assert_eq!((seg.classes, seg.coefficients), (1, 32));
        assert!(matches!(OutputLayout::new(&[1, 36, 2100], Some(&[1, 32, 80, 80])), Err(DecodeError::OutputShape(_))));
        assert!(matches!(OutputLayout::new(&[2100, 5], None), Err(DecodeError::OutputShape(_))));
        assert!(matches!(OutputLayout::new(&[1, 37, 2100], Some(&[32, 80, 80])), Err(DecodeError::ProtoShape(_))));
        let e = OutputLayout::new(&[1, 4, 10], None).unwrap_err().to_string();
        assert!(e.contains("[1, 4, 10]") && e.contains("YOLOv8"), "{e}");
    }

    #[test]
    fn filter_and_per_class_nms() {
        // two classes; anchors: (cx, cy, w, h, s0, s1)
        let a = vec![
            vec![50.0, 50.0, 20.0, 20.0, 0.9, 0.1],    // kept
            vec![52.0, 50.0, 20.0, 20.0, 0.8, 0.1],    // IoU 0.82 with the first, same class: suppressed
            vec![52.0, 50.0, 20.0, 20.0, 0.1, 0.7],    // same place, other class: kept
            vec![150.0, 50.0, 20.0, 20.0, 0.3, 0.0],   // below confidence 0.4
            vec![10.0, 10.0, 4.0, 4.0, f32::NAN, 0.0], // NaN score
            vec![100.0, 100.0, 10.0, 10.0, 0.5, 0.0],  // kept
        ];
        let l = OutputLayout::new(&[1, 6, a.len()], None).unwrap();
        let p = DecodeParams { confidence: 0.4, iou: 0.45, max_detections: 300 };
        let d = decode(&output(&a), l, p).unwrap();
        assert_eq!(d.iter().map(|d| (d.class, d.score)).collect::<Vec<_>>(), [(0, 0.9), (1, 0.7), (0, 0.5)]);
        assert_eq!(d[0].box_input, [40.0, 40.0, 60.0, 60.0]);
        let d = decode(&output(&a), l, DecodeParams { max_detections: 1, ..p }).unwrap();
        assert_eq!(d.len(), 1);
        assert!(matches!(decode(&[0.0; 5], l, p), Err(DecodeError::Length { .. })));
        // boxes back to a 640x480 frame through a 320x320 letterbox
        let lb = Letterbox::new(640, 480, 320, 320);
        let det = Detection { box_input: [40.0, 60.0, 60.0, 80.0], score: 1.0, class: 0, coefficients: vec![] };
        assert_eq!(det.box_image(&lb), [80.0, 40.0, 120.0, 80.0]);
    }

    #[test]
    fn image_area_counts_what_to_image_makes() {
        // a pseudo-random mask on a 320x256 input, back to 640x480 and to an odd 333x251
        let mut state = 7u64;
        let data: Vec<bool> = (0..320 * 256)
            .map(|_| {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                state >> 62 == 0
            })
            .collect();
        let m = Mask { width: 320, height: 256, data };
        for (w, h) in [(640, 480), (333, 251), (160, 120)] {
            let lb = Letterbox::new(w, h, 320, 256);
            assert_eq!(m.image_area(&lb, w, h), m.to_image(&lb, w, h).count(), "{w}x{h}");
        }
    }

    #[test]
    fn masks_from_prototypes() {
        // 2 prototypes at 4x4 for an 8x8 input: proto 0 is +10 everywhere, proto 1 is +10 on the
        // left half; coefficients (-1, 2) give logit +10 left, -10 right.
        let (mh, mw) = (4, 4);
        let mut protos = vec![10.0f32; 2 * mh * mw];
        for y in 0..mh {
            for x in 0..mw {
                protos[mh * mw + y * mw + x] = if x < 2 { 10.0 } else { 0.0 };
            }
        }
        let d = Detection { box_input: [0.0, 0.0, 8.0, 8.0], score: 0.9, class: 0, coefficients: vec![-1.0, 2.0] };
        let m = mask(&d, &protos, [2, mh, mw], 8, 8).unwrap();
        for y in 0..8 {
            for x in 0..8 {
                assert_eq!(m.data[y * 8 + x], x < 4, "({x}, {y})");
            }
        }
        // cropped to the box: only its top-left quarter survives
        let d2 = Detection { box_input: [0.0, 0.0, 4.0, 4.0], ..d.clone() };
        let m2 = mask(&d2, &protos, [2, mh, mw], 8, 8).unwrap();
        assert_eq!(m2.count(), 16);
        assert!((0..8).all(|x| !m2.data[7 * 8 + x]), "nothing in the bottom row");
        assert!(mask(&d, &protos[1..], [2, mh, mw], 8, 8).is_err());
        // to the original image: an 8x6 image letterboxed into 8x8 has one padding row top and bottom
        let lb = Letterbox::new(8, 6, 8, 8);
        let full = m.to_image(&lb, 8, 6);
        assert_eq!(full.count(), 4 * 6);
        assert_eq!(m.image_area(&lb, 8, 6), 4 * 6);
    }
}
