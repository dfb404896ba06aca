//! Decoding against golden outputs: for the tiny YOLOv8-layout models of tests/fixtures/models
//! and a test image, the Rust letterbox, inference and decoding match Python onnxruntime with a
//! numpy reference of ultralytics' post-processing (scripts/make_perception_goldens.py): input
//! within 1/255, the same detections, boxes within 1 px, mask IoU ≥ 0.99. Also the load-time
//! checks: a model that is not a YOLOv8 export is refused, a model of another input size works.
use std::path::PathBuf;

use serde_json::Value;
use smoke_perception::decode::{decode, mask, DecodeParams, Mask};
use smoke_perception::image::RgbImage;
use smoke_perception::letterbox::Letterbox;
use smoke_perception::runtime::{environment, library_path, ModelError, Task, Threads, YoloModel, ORT_DYLIB_PATH};

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures")
}

fn env() -> ort::environment::Environment {
    let lib = std::env::var(ORT_DYLIB_PATH).unwrap_or_else(|_| {
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../.local/lib/libonnxruntime.so.1.31.1").display().to_string()
    });
    environment(&library_path(&lib).expect("run scripts/setup.sh")).expect("ONNX Runtime loads")
}

/// The formula of make_perception_goldens.py's test image.
fn test_image(w: usize, h: usize) -> RgbImage {
    let mut data = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        for x in 0..w {
            let r = (x * 3 + y * 2) % 256;
            let g = (255 * y) / (h - 1);
            let b = if (20..44).contains(&x) && (10..34).contains(&y) { 250 } else { (x * 5) % 128 };
            data.extend_from_slice(&[r as u8, g as u8, b as u8]);
        }
    }
    RgbImage { width: w, height: h, data }
}

fn from_rle(rows: &Value, w: usize) -> Vec<bool> {
    let mut out = Vec::new();
    for r in rows.as_array().unwrap() {
        let mut row = vec![false; w];
        let runs: Vec<usize> = r.as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as usize).collect();
        for p in runs.chunks(2) {
            row[p[0]..p[0] + p[1]].iter_mut().for_each(|v| *v = true);
        }
        out.extend(row);
    }
    out
}

fn iou(a: &[bool], b: &[bool]) -> f64 {
    let inter = a.iter().zip(b).filter(|(x, y)| **x && **y).count();
    let union = a.iter().zip(b).filter(|(x, y)| **x || **y).count();
    if union == 0 {
        1.0
    } else {
        inter as f64 / union as f64
    }
}

fn check(name: &str, task: Task) {
    let golden: Value = serde_json::from_str(&std::fs::read_to_string(fixtures().join(format!("goldens/{name}.json"))).unwrap()).unwrap();
    let bytes = std::fs::read(fixtures().join(format!("goldens/{name}.input.bin"))).unwrap();
    let golden_input: Vec<f32> = bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
    let e = env();
    let mut m = YoloModel::load(&e, &fixtures().join(format!("models/{name}.onnx")), Threads { intra: 1, spinning: false }).unwrap();
    assert_eq!(m.task, task);
    let (iw, ih) = (golden["image"][0].as_u64().unwrap() as usize, golden["image"][1].as_u64().unwrap() as usize);
    assert_eq!((m.input_w as u64, m.input_h as u64), (golden["input"][0].as_u64().unwrap(), golden["input"][1].as_u64().unwrap()));
    let lb = Letterbox::new(iw, ih, m.input_w, m.input_h);
    let ours = lb.input(&test_image(iw, ih));
    let worst = ours.iter().zip(&golden_input).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    assert!(worst <= 1.0 / 255.0 + 1e-6, "{name}: letterbox differs by {worst}");
    // decode from the golden input, so the comparison is of inference + decoding alone
    let out = m.run(golden_input).unwrap();
    let p = DecodeParams { confidence: golden["confidence"].as_f64().unwrap() as f32, iou: golden["iou"].as_f64().unwrap() as f32, max_detections: 300 };
    let dets = decode(&out.output0, m.layout, p).unwrap();
    let want = golden["detections"].as_array().unwrap();
    assert!(want.len() >= 5, "{name}: the golden should hold several detections");
    assert_eq!(dets.len(), want.len(), "{name}: number of detections");
    let mut nonempty_masks = 0;
    for (k, (d, g)) in dets.iter().zip(want).enumerate() {
        let gb: Vec<f32> = g["box_image"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap() as f32).collect();
        let b = d.box_image(&lb);
        for i in 0..4 {
            assert!((b[i] - gb[i]).abs() <= 1.0, "{name} #{k}: box {b:?} vs {gb:?}");
        }
        assert!((d.score - g["score"].as_f64().unwrap() as f32).abs() < 1e-4, "{name} #{k}: score");
        assert_eq!(d.class as u64, g["class"].as_u64().unwrap());
        if task == Task::Segment {
            let protos = out.protos.as_ref().unwrap();
            let Mask { data, .. } = mask(d, protos, m.proto_shape.unwrap(), m.input_w, m.input_h).unwrap();
            let gm = from_rle(&golden["masks"][k], m.input_w);
            nonempty_masks += usize::from(gm.iter().any(|&v| v));
            let i = iou(&data, &gm);
            assert!(i >= 0.99, "{name} #{k}: mask IoU {i}");
        }
    }
    if task == Task::Segment {
        assert!(nonempty_masks * 2 >= dets.len(), "{name}: most golden masks should be non-empty ({nonempty_masks} of {})", dets.len());
    }
}

#[test]
fn detection_matches_the_python_reference() {
    check("tiny_det", Task::Detect);
}

#[test]
fn segmentation_matches_the_python_reference() {
    check("tiny_seg", Task::Segment);
}

#[test]
fn a_model_of_another_input_size_works() {
    check("tiny_det_96x64", Task::Detect);
}

#[test]
fn a_model_that_is_not_yolo_is_refused() {
    let e = env();
    let err = YoloModel::load(&e, &fixtures().join("models/not_yolo.onnx"), Threads { intra: 1, spinning: false }).err().expect("refused");
    assert!(matches!(err, ModelError::NotYolo { .. }), "{err}");
    let s = err.to_string();
    assert!(s.contains("not_yolo.onnx") && s.contains("[1, 12288]"), "{s}");
}
