//! The shipped policy (`models/ppo_policy.onnx`) on ONNX Runtime against the outputs torch gave for
//! the same observations when it was exported (`tests/fixtures/ppo_policy_golden.json`, written by
//! `scripts/train_ppo.py export`).
use std::path::{Path, PathBuf};

use plume_controller::policy::{OnnxPolicy, Policy};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The library setup.sh installs (scripts/test.sh also exports ORT_DYLIB_PATH).
fn library() -> String {
    std::env::var("ORT_DYLIB_PATH").unwrap_or_else(|_| root().join(".local/lib/libonnxruntime.so.1.31.1").display().to_string())
}

fn unhex(s: &str) -> Vec<u8> {
    (0..s.len()).step_by(2).map(|i| u8::from_str_radix(&s[i..i + 2], 16).expect("hex")).collect()
}

#[test]
fn the_shipped_policy_gives_what_torch_gave() {
    let golden: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(root().join("tests/fixtures/ppo_policy_golden.json")).unwrap()).unwrap();
    let mut policy = OnnxPolicy::load(&library(), &root().join("models").join(golden["model"].as_str().unwrap())).unwrap();
    let shape: Vec<usize> = golden["shape"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as usize).collect();
    assert_eq!(policy.input(), (shape[0], shape[1]));
    let n: usize = shape.iter().product();
    let cases = golden["observations_bits_hex"].as_array().unwrap();
    assert!(cases.len() >= 4);
    for (i, hex) in cases.iter().enumerate() {
        let bits = unhex(hex.as_str().unwrap());
        let obs: Vec<u8> = (0..n).map(|k| if bits[k / 8] & (0x80 >> (k % 8)) != 0 { 255 } else { 0 }).collect();
        let got = policy.probabilities(&obs).unwrap();
        let want: Vec<f64> = golden["probs"][i].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        for (g, w) in got.iter().zip(&want) {
            assert!((f64::from(*g) - w).abs() < 1e-4, "observation {i}: {got:?} against torch's {want:?}");
        }
    }
}
