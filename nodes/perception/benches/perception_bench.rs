//! smoke_perception benchmark (plain `main`, no harness):
//! `taskset -c 1 cargo bench -p smoke_perception --bench perception_bench [-- MODEL.onnx ...]`
//!
//! For each model (default: the shipped models/smoke_seg_320x256.onnx and, if present,
//! models/smoke_seg_320x256_int8.onnx), one intra-op thread, no spinning, as the node runs by
//! default: the 640x480 camera frames of tests/fixtures/frames (a view from inside the plume and
//! one from above) through the node's own frame functions — segment mode (image check, letterbox,
//! inference, decoding, masks, the chosen segment and the 320x320 smoke/mask) and detect mode
//! (boxes only) — and prints p50 / p90 / p99 of each stage and of the whole frame, in ms.
//! `taskset` pins the process to one core, so that ONNX Runtime's and the decoder's work share
//! it as on a companion computer's single spare core.

use std::path::{Path, PathBuf};

use plume_interfaces::sensor_msgs::Image;
use plume_interfaces::std_msgs::Header;
use smoke_perception::decode::DecodeParams;
use smoke_perception::onnx::{environment, library_path, Threads, YoloModel, ORT_DYLIB_PATH};
use smoke_perception::pipeline::{detect_frame, segment_frame, Timings};

const WARMUP: usize = 10;
const FRAMES: usize = 200;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn frame(path: &Path) -> Image {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file)).read_info().expect("a PNG");
    let mut data = vec![0; reader.output_buffer_size().expect("PNG size")];
    let info = reader.next_frame(&mut data).expect("PNG data");
    assert_eq!(info.color_type, png::ColorType::Rgb, "{}: RGB8 expected", path.display());
    data.truncate(info.buffer_size());
    Image { header: Header::default(), height: info.height, width: info.width, encoding: "rgb8".into(), is_bigendian: 0, step: info.width * 3, data }
}

fn pct(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn report(label: &str, t: &[Timings]) {
    let mut cols: [Vec<f64>; 4] = Default::default();
    for x in t {
        cols[0].push(x.pre_ms);
        cols[1].push(x.infer_ms);
        cols[2].push(x.post_ms);
        cols[3].push(x.pre_ms + x.infer_ms + x.post_ms);
    }
    let names = ["pre", "infer", "post", "total"];
    let mut line = format!("{label:<34}");
    for (n, c) in names.iter().zip(cols.iter_mut()) {
        line += &format!(" {n} {:5.2}/{:5.2}/{:5.2}", pct(c, 0.5), pct(c, 0.9), pct(c, 0.99));
    }
    println!("{line}");
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    let models: Vec<PathBuf> = if args.is_empty() {
        ["models/smoke_seg_320x256.onnx", "models/smoke_seg_320x256_int8.onnx"].iter().map(|m| root().join(m)).filter(|p| p.exists()).collect()
    } else {
        args.iter().map(PathBuf::from).collect()
    };
    assert!(!models.is_empty(), "no model: models/smoke_seg_320x256.onnx is missing");
    let lib = std::env::var(ORT_DYLIB_PATH).unwrap_or_else(|_| root().join(".local/lib/libonnxruntime.so.1.31.1").display().to_string());
    let env = environment(&library_path(&lib).expect("ONNX Runtime: run scripts/setup.sh")).expect("ONNX Runtime loads");
    let frames = [("inside", frame(&root().join("tests/fixtures/frames/inside.png"))), ("top_down", frame(&root().join("tests/fixtures/frames/top_down.png")))];
    let seg_p = DecodeParams { confidence: 0.25, iou: 0.7, max_detections: 100 };
    let det_p = DecodeParams { confidence: 0.4, iou: 0.45, max_detections: 100 };
    println!("per stage p50/p90/p99 in ms over {FRAMES} frames, 1 intra-op thread (640x480 rgb8 in)");
    for path in &models {
        let mut m = YoloModel::load(&env, path, Threads { intra: 1, spinning: false }).unwrap_or_else(|e| panic!("{e}"));
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        println!("{name}: input {}x{}", m.input_w, m.input_h);
        for (view, img) in &frames {
            let mut t = Vec::with_capacity(FRAMES);
            let mut valid = 0;
            for i in 0..WARMUP + FRAMES {
                let (seg, _mask, tm) = segment_frame(&mut m, img, seg_p, 200, 320).expect("segment frame");
                if i >= WARMUP {
                    t.push(tm);
                    valid += usize::from(seg.valid);
                }
            }
            report(&format!("  segment {view} ({valid}/{FRAMES} valid)"), &t);
        }
        for (view, img) in &frames {
            let mut t = Vec::with_capacity(FRAMES);
            let mut boxes = 0;
            for i in 0..WARMUP + FRAMES {
                let (d, tm) = detect_frame(&mut m, img, det_p).expect("detect frame");
                if i >= WARMUP {
                    t.push(tm);
                    boxes += d.detections.len();
                }
            }
            report(&format!("  detect {view} ({boxes} boxes)"), &t);
        }
    }
}
