//! The errors a policy file that is missing or not a policy gets, and a library that is not there.
use std::path::{Path, PathBuf};

use plume_controller::policy::{OnnxPolicy, Policy, PolicyError};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The library setup.sh installs (scripts/test.sh also exports ORT_DYLIB_PATH).
fn library() -> String {
    std::env::var("ORT_DYLIB_PATH").unwrap_or_else(|_| root().join(".local/lib/libonnxruntime.so.1.31.1").display().to_string())
}

#[test]
fn a_missing_or_foreign_file_is_named() {
    let e = OnnxPolicy::load(&library(), Path::new("/nonexistent/policy.onnx")).err().unwrap();
    assert!(matches!(e, PolicyError::Missing(_)) && e.to_string().contains("scripts/train_ppo.py"), "{e}");
    // a YOLOv8 export is an ONNX model but not a policy
    let e = OnnxPolicy::load(&library(), &root().join("tests/fixtures/models/tiny_seg.onnx")).err().unwrap();
    assert!(matches!(e, PolicyError::NotPolicy { .. }) && e.to_string().contains("uint8"), "{e}");
    let e = OnnxPolicy::load("/nonexistent/libonnxruntime.so", &root().join("tests/fixtures/models/tiny_seg.onnx")).err().unwrap();
    assert!(e.to_string().contains("/nonexistent/libonnxruntime.so"), "{e}");
}

#[test]
fn a_policy_whose_input_is_not_named_obs_is_refused_at_load() {
    // the fixture with its input renamed obx (every 3-byte name "obs" in the protobuf: the graph's
    // input and the node reading it), which the controller's run would feed as obs
    let bytes = std::fs::read(root().join("tests/fixtures/models/tiny_policy.onnx")).unwrap();
    let renamed: Vec<u8> = {
        let mut b = bytes.clone();
        let mut i = 0;
        while i + 4 <= b.len() {
            if &b[i..i + 4] == b"\x03obs" {
                b[i + 3] = b'x';
            }
            i += 1;
        }
        b
    };
    assert_ne!(renamed, bytes);
    let path = std::env::temp_dir().join(format!("plumetrack-policy-obx-{}.onnx", std::process::id()));
    std::fs::write(&path, &renamed).unwrap();
    let e = OnnxPolicy::load(&library(), &path).err();
    std::fs::remove_file(&path).unwrap();
    let e = e.expect("a policy with its input named obx loads");
    assert!(matches!(e, PolicyError::NotPolicy { .. }) && e.to_string().contains("input named obx, expected obs"), "{e}");
}

#[test]
fn a_policy_file_gives_its_input_and_probabilities() {
    // the fixture steers toward the smoke (scripts/make_test_models.py)
    let mut p = OnnxPolicy::load(&library(), &root().join("tests/fixtures/models/tiny_policy.onnx")).unwrap();
    assert_eq!(p.input(), (2, 16));
    let left: Vec<u8> = (0..2 * 16 * 16).map(|i| if i % 16 < 6 { 255 } else { 0 }).collect();
    let probs = p.probabilities(&left).unwrap();
    assert!((probs.iter().sum::<f32>() - 1.0).abs() < 1e-5, "{probs:?}");
    assert_eq!(plume_controller::drl::arg_max(&probs), plume_tracking::drl::Action::Left, "{probs:?}");
    let e = p.probabilities(&left[..100]).unwrap_err().to_string();
    assert!(e.contains("observation of 100 bytes, expected 512"), "{e}");
}
