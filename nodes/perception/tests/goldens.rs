//! Decoding against golden outputs: the Rust letterbox, inference and decoding match Python
//! onnxruntime with ultralytics' own pre- and post-processing (scripts/make_perception_goldens.py):
//! input within 1/255, the same detections, boxes within 1 px, mask IoU ≥ 0.99 — for the tiny
//! YOLOv8-layout models of tests/fixtures/models on a test image, and for the shipped models of
//! models/ on camera frames of the held-out set (tests/fixtures/frames). Also the load-time checks:
//! a model that is not a YOLOv8 export is refused, models of other input sizes work.
use std::path::PathBuf;

use plume_interfaces::image::RgbImage;
use serde_json::Value;
use smoke_perception::decode::{decode, mask, DecodeParams, Mask};
use smoke_perception::letterbox::Letterbox;
use smoke_perception::onnx::{environment, library_path, ModelError, Task, Threads, YoloModel, ORT_DYLIB_PATH};

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures")
}

fn env() -> ort::environment::Environment {
    let lib = std::env::var(ORT_DYLIB_PATH)
        .unwrap_or_else(|_| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../.local/lib/libonnxruntime.so.1.31.1").display().to_string());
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

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// An RGB8 PNG (the camera frames and ultralytics' letterboxed inputs of the goldens).
fn read_png(path: &std::path::Path) -> RgbImage {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file)).read_info().unwrap();
    let mut data = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut data).unwrap();
    assert_eq!((info.color_type, info.bit_depth), (png::ColorType::Rgb, png::BitDepth::Eight), "{}", path.display());
    data.truncate(info.buffer_size());
    RgbImage { width: info.width as usize, height: info.height as usize, data }
}

/// NCHW float in [0, 1] from an RGB image of the input size.
fn nchw(img: &RgbImage) -> Vec<f32> {
    let plane = img.width * img.height;
    let mut out = vec![0.0f32; 3 * plane];
    for (i, px) in img.data.chunks_exact(3).enumerate() {
        for c in 0..3 {
            out[c * plane + i] = f32::from(px[c]) / 255.0;
        }
    }
    out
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

/// `min_detections`: how many the golden must hold for the case to test anything.
fn check(name: &str, task: Task, min_detections: usize) {
    let golden: Value = serde_json::from_str(&std::fs::read_to_string(fixtures().join(format!("goldens/{name}.json"))).unwrap()).unwrap();
    let e = env();
    let model = root().join(golden["model"].as_str().unwrap());
    let mut m = YoloModel::load(&e, &model, Threads { intra: 1, spinning: false }).unwrap();
    assert_eq!(m.task, task);
    let (iw, ih) = (golden["image"][0].as_u64().unwrap() as usize, golden["image"][1].as_u64().unwrap() as usize);
    assert_eq!((m.input_w as u64, m.input_h as u64), (golden["input"][0].as_u64().unwrap(), golden["input"][1].as_u64().unwrap()));
    let (image, golden_input) = match golden["image_file"].as_str().unwrap() {
        "formula" => {
            let bytes = std::fs::read(fixtures().join(format!("goldens/{name}.input.bin"))).unwrap();
            (test_image(iw, ih), bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect::<Vec<f32>>())
        }
        file => (read_png(&root().join(file)), nchw(&read_png(&fixtures().join(format!("goldens/{name}.input.png"))))),
    };
    assert_eq!((image.width, image.height), (iw, ih));
    let lb = Letterbox::new(iw, ih, m.input_w, m.input_h);
    let ours = lb.input(&image);
    let worst = ours.iter().zip(&golden_input).map(|(a, b)| (a - b).abs()).fold(0.0f32, f32::max);
    assert!(worst <= 1.0 / 255.0 + 1e-6, "{name}: letterbox differs by {worst}");
    // decode from the golden input, so the comparison is of inference + decoding alone
    let out = m.run(golden_input).unwrap();
    let p = DecodeParams { confidence: golden["confidence"].as_f64().unwrap() as f32, iou: golden["iou"].as_f64().unwrap() as f32, max_detections: 300 };
    let dets = decode(&out.output0, m.layout, p).unwrap();
    let want = golden["detections"].as_array().unwrap();
    assert!(want.len() >= min_detections, "{name}: the golden should hold at least {min_detections} detection(s)");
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
    check("tiny_det", Task::Detect, 5);
}

#[test]
fn segmentation_matches_the_python_reference() {
    check("tiny_seg", Task::Segment, 5);
}

#[test]
fn a_model_of_another_input_size_works() {
    check("tiny_det_96x64", Task::Detect, 5);
}

#[test]
fn the_shipped_model_matches_ultralytics_inside_the_plume() {
    check("smoke_seg_320x256_inside", Task::Segment, 1);
}

#[test]
fn the_shipped_model_matches_ultralytics_from_above() {
    check("smoke_seg_320x256_top_down", Task::Segment, 1);
}

#[test]
fn a_square_export_of_the_shipped_model_matches_ultralytics() {
    check("smoke_seg_320_inside", Task::Segment, 1);
}

#[test]
fn a_model_that_is_not_yolo_is_refused() {
    let e = env();
    let err = YoloModel::load(&e, &fixtures().join("models/not_yolo.onnx"), Threads { intra: 1, spinning: false }).err().expect("refused");
    assert!(matches!(err, ModelError::NotYolo { .. }), "{err}");
    let s = err.to_string();
    assert!(s.contains("not_yolo.onnx") && s.contains("[1, 12288]"), "{s}");
}
