//! Embeds every `.msg`/`.srv` file under `ros/` so that each type can hand out its
//! ROS 2 definition text (for MCAP `ros2msg` schemas and for the Python tools).
use std::{env, fs, path::Path};

fn main() {
    // read at run time: a build-script binary reused from another checkout must not look there
    let manifest = env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR for build scripts");
    let root = Path::new(&manifest).join("ros");
    println!("cargo:rerun-if-changed={}", root.display());
    let mut entries = Vec::new();
    for pkg in sorted_dir(&root) {
        for kind in ["msg", "srv"] {
            let dir = pkg.join(kind);
            if !dir.is_dir() {
                continue;
            }
            println!("cargo:rerun-if-changed={}", dir.display());
            for file in sorted_dir(&dir) {
                let stem = file.file_stem().and_then(|s| s.to_str()).expect("utf-8 file name");
                let pkg_name = pkg.file_name().and_then(|s| s.to_str()).expect("utf-8 package");
                entries.push(format!("    (\"{pkg_name}/{kind}/{stem}\", include_str!({:?})),\n", file.display().to_string()));
                println!("cargo:rerun-if-changed={}", file.display());
            }
        }
    }
    let out = Path::new(&env::var("OUT_DIR").expect("OUT_DIR")).join("definitions.rs");
    let body = format!(
        "/// Every embedded definition: (`pkg/msg/Name` or `pkg/srv/Name`, file text).\npub static DEFINITIONS: &[(&str, &str)] = &[\n{}];\n",
        entries.concat()
    );
    fs::write(out, body).expect("write definitions.rs");
}

fn sorted_dir(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = fs::read_dir(dir).unwrap_or_else(|e| panic!("read {}: {e}", dir.display())).map(|e| e.expect("dir entry").path()).collect();
    v.sort();
    v
}
