//! `plume_cdr`: CDR bytes of plumetrack's interface types, for cross-checks with other DDS stacks.
//!
//! - `plume_cdr samples [SEED...]`: one JSON object per line for every type and seed:
//!   `{"type": "pkg/msg/Name", "dds_type": "...", "seed": N, "value": {...}, "cdr_hex": "..."}`.
//! - `plume_cdr encode TYPE JSON`: the CDR payload of one value, as hex.
//! - `plume_cdr decode TYPE HEX`: the value of a CDR payload, as JSON.
//! - `plume_cdr definition TYPE`: the full definition text (MCAP `ros2msg` form).
use std::process::ExitCode;

use plume_interfaces::{cdr_from_json, dds_type_name, definitions, json_from_cdr, registered_types, sample_json};

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn unhex(s: &str) -> Result<Vec<u8>, String> {
    if !s.len().is_multiple_of(2) {
        return Err("hex string has an odd length".into());
    }
    (0..s.len()).step_by(2).map(|i| u8::from_str_radix(&s[i..i + 2], 16).map_err(|e| format!("bad hex at {i}: {e}"))).collect()
}

fn run(args: &[String]) -> Result<(), String> {
    match args.first().map(String::as_str) {
        Some("samples") => {
            let seeds: Vec<u64> = if args.len() > 1 {
                args[1..].iter().map(|s| s.parse().map_err(|e| format!("seed {s:?}: {e}"))).collect::<Result<_, _>>()?
            } else {
                vec![0, 7]
            };
            for t in registered_types() {
                for &seed in &seeds {
                    let value = sample_json(t, seed).map_err(|e| e.to_string())?;
                    let bytes = cdr_from_json(t, &value).map_err(|e| e.to_string())?;
                    let line = serde_json::json!({
                        "type": t, "dds_type": dds_type_name(t), "seed": seed, "value": value, "cdr_hex": hex(&bytes),
                    });
                    println!("{line}");
                }
            }
            Ok(())
        }
        Some("encode") if args.len() == 3 => {
            let value: serde_json::Value = serde_json::from_str(&args[2]).map_err(|e| format!("JSON: {e}"))?;
            println!("{}", hex(&cdr_from_json(&args[1], &value).map_err(|e| e.to_string())?));
            Ok(())
        }
        Some("decode") if args.len() == 3 => {
            println!("{}", json_from_cdr(&args[1], &unhex(&args[2])?).map_err(|e| e.to_string())?);
            Ok(())
        }
        Some("definition") if args.len() == 2 => {
            print!("{}", definitions::full_definition(&args[1]).map_err(|e| e.to_string())?);
            Ok(())
        }
        _ => Err("usage: plume_cdr samples [SEED...] | encode TYPE JSON | decode TYPE HEX | definition TYPE".into()),
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("plume_cdr: {e}");
            ExitCode::from(2)
        }
    }
}
