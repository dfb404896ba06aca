//! A file that is not ONNX Runtime is refused with its path named. Its own test binary: `ort`
//! loads the library once per process, so this must run before anything loads the real one.
use smoke_perception::onnx::{environment, ModelError};

#[test]
fn a_file_that_is_not_the_library_is_refused() {
    let not_lib = std::env::temp_dir().join(format!("not-a-library-{}.so", std::process::id()));
    std::fs::write(&not_lib, b"not an ELF file").unwrap();
    let Err(e) = environment(&not_lib) else { panic!("{} was accepted as ONNX Runtime", not_lib.display()) };
    std::fs::remove_file(&not_lib).ok();
    assert!(matches!(e, ModelError::LibraryLoad { .. }), "{e}");
    assert!(e.to_string().contains(&not_lib.display().to_string()), "{e}");
}
