//! The AFL harness: `plume_fuzz TARGET` runs the target on AFL's inputs when built with
//! `cargo afl build` (scripts/fuzz.sh). Built with plain cargo (no AFL runtime to link), it
//! runs the target once on standard input, to replay a crash: `plume_fuzz mavlink < crash`.
fn main() {
    let name = std::env::args().nth(1).unwrap_or_default();
    let Some(f) = plume_fuzz::target(&name) else {
        let names: Vec<&str> = plume_fuzz::TARGETS.iter().map(|(n, _)| *n).collect();
        eprintln!("plume_fuzz: name a target: {}", names.join(", "));
        std::process::exit(2);
    };
    run(f);
}

#[cfg(fuzzing)]
fn run(f: fn(&[u8])) {
    afl::fuzz!(|data: &[u8]| f(data));
}

#[cfg(not(fuzzing))]
fn run(f: fn(&[u8])) {
    use std::io::Read;
    let mut data = Vec::new();
    if let Err(e) = std::io::stdin().read_to_end(&mut data) {
        eprintln!("plume_fuzz: cannot read standard input: {e}");
        std::process::exit(2);
    }
    f(&data);
}
