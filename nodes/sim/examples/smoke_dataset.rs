//! Renders a perception dataset: camera frames of randomised plumes, looks and views with their
//! ground-truth smoke masks.
//!
//! `cargo run --release -p plume_sim --example smoke_dataset -- OUTPUT_DIR COUNT [SEED]`
//!
//! Writes `OUTPUT_DIR/images/NNNNNN.png` (RGB, 640x480, the simulator's camera),
//! `OUTPUT_DIR/masks/NNNNNN.png` (mono, 255 where the smoke is optically thick: optical depth
//! k_ext·τ ≥ 1 seen from outside the plume, ≥ 4 from inside it — see `label_optical_depth`) and
//! `OUTPUT_DIR/frames.jsonl` (one line per frame: view kind and the placement it came from,
//! visibility at the camera, label threshold, camera pose, look, plume and wind settings, fraction
//! of smoke pixels).
//! `scripts/make_smoke_dataset.py` turns the masks into YOLO labels.
//!
//! Frames come in episodes of `FRAMES_PER_EPISODE`: one plume (random seed, source strength and
//! spread, one of the paper's wind scenarios turned to a random heading and scaled), spun up, then
//! seen from a different random view every few seconds. Views (shares of the placements):
//! - `top_down` (35 %): 20–70 m above a random part of the plume, pitch −90°…−60°, any heading —
//!   the search phase, where the paper detects the plume with boxes;
//! - `inside` (35 %): in the plume, 1.5–12 m up, looking upwind ±35°, pitch 0…−35° — the tracking
//!   phase, where the paper segments the densest part; placed where the smoke around the camera
//!   lets it see at least 1.5–30 m (meteorological visibility, log-uniform: a third of them under
//!   4 m): from clear views of the denser column ahead down to the white-out of the simulator's
//!   default plume — about 8 m at the start of a run, 2–4 m in its core, where a tracking drone
//!   flies — in which the dense smoke is every direction the plume extends in;
//! - `approach` (20 %): 8–40 m from the plume, looking at it; a quarter of them turned toward the
//!   sun (glare);
//! - `away` (10 %): 60–150 m to the side of the plume looking away from it, pitch +15°…−40°:
//!   negatives with clouds, sun and bright ground but (usually) no smoke.
//!
//! `inside` and `approach` frames are named, and labelled, by where the camera ends up, not by
//! which of the two placed it: `inside` where the visibility at the camera is under
//! `IN_SMOKE_VISIBILITY_M` (in the smoke), else `approach`. Placed by puffs that spread and drift,
//! an `approach` camera can stand in the plume's haze and an `inside` one in clear air beside the
//! column; named by the placement, look-alike frames would be labelled at optical depth 1 and 4.
//!
//! Every frame has its own random look (`Look::random`: sun, exposure, smoke colour and
//! extinction, haze, distractor clouds, ground cover, noise, blur), but `DEFAULT_LOOK_SHARE` of
//! them the simulator's default look, the one its runs use. Deterministic in SEED.

use anyhow::{bail, Context, Result};
use plume_sim::appearance::Look;
use plume_sim::camera::{CameraParams, CameraPose};
use plume_sim::plume::{Plume, PlumeParams};
use plume_sim::render::{write_png, Renderer};
use plume_sim::rng::Rng;
use plume_sim::wind::{scenario, WindModel};
use serde_json::json;
use std::f64::consts::{FRAC_PI_2, PI, TAU};
use std::io::Write;
use std::path::PathBuf;

const FRAMES_PER_EPISODE: usize = 8;
const DT_S: f64 = 0.2;
const SCENARIOS: [&str; 4] = ["S", "UL", "UH", "U3D"];
/// Share of frames in the simulator's default look (`render.look_seed` 0): the closed-loop runs
/// see that look, so the model must know it, not only random ones.
const DEFAULT_LOOK_SHARE: f64 = 0.15;
/// The labelled smoke of a view: optical depth (k_ext·τ along the pixel's ray) at least this. A
/// fixed column density would not do: with the extinction randomised over 2000–8000 m²/kg the same
/// density looks thin in one frame and opaque in another. From outside the plume (above, beside,
/// away) the label is its visible body, optical depth 1 (it hides 63 % of what lies behind it):
/// from above, the band a person would outline and the paper's detector boxes. From inside, every
/// ray soon passes optical depth 1, so the label is the denser smoke the paper segments there,
/// optical depth 4 — the simulator's ground-truth mask for the DRL policy
/// (`render.mask_threshold_kgpm2`, 1e-3 kg/m² at the default extinction).
fn label_optical_depth(view: &str) -> f64 {
    if view == "inside" {
        4.0
    } else {
        1.0
    }
}

/// A camera is in the smoke where the meteorological visibility (3.912 / (k_ext·c)) is under this,
/// m: the top of the range the `inside` views are placed in.
const IN_SMOKE_VISIBILITY_M: f64 = 30.0;

/// Meteorological visibility at `pos`, m (capped at 1e6: clear air).
fn visibility_m(plume: &Plume, look: &Look, pos: [f64; 3]) -> f64 {
    (3.912 / (look.extinction_m2pkg * plume.concentration(pos)).max(1e-9)).min(1e6)
}

/// The kind of a placed view by where its camera is (see the module docs): `inside` and
/// `approach` by `visibility`, the others as placed.
fn kind_at(placed: &'static str, visibility: f64) -> &'static str {
    match placed {
        "inside" | "approach" if visibility < IN_SMOKE_VISIBILITY_M => "inside",
        "inside" | "approach" => "approach",
        other => other,
    }
}

struct Episode {
    plume: Plume,
    wind: WindModel,
    /// Heading the wind is turned by, rad, and its speed factor.
    turn: f64,
    scale: f64,
    t_s: f64,
    settings: serde_json::Value,
}

impl Episode {
    fn new(rng: &mut Rng) -> Result<Episode> {
        let name = SCENARIOS[(rng.uniform() * SCENARIOS.len() as f64) as usize % SCENARIOS.len()];
        let wind = WindModel::new(&scenario(name).context("wind scenario")?)?;
        let p = PlumeParams { source_kgps: (rng.range(0.02f64.ln(), 0.12f64.ln())).exp(), growth_m2ps: rng.range(0.18, 0.4), ..PlumeParams::default() };
        let plume = Plume::new(&p, rng.next_u64())?;
        let turn = rng.range(0.0, TAU);
        let scale = rng.range(0.6, 1.4);
        let settings = json!({"scenario": name, "wind_turn_deg": turn.to_degrees(), "wind_scale": scale,
            "source_kgps": p.source_kgps, "growth_m2ps": p.growth_m2ps});
        let mut e = Episode { plume, wind, turn, scale, t_s: 0.0, settings };
        e.advance(rng.range(45.0, 75.0));
        Ok(e)
    }

    fn wind_at(&self, t_s: f64) -> [f64; 3] {
        let v = self.wind.velocity(t_s);
        let (s, c) = self.turn.sin_cos();
        [self.scale * (c * v[0] - s * v[1]), self.scale * (s * v[0] + c * v[1]), self.scale * v[2]]
    }

    fn advance(&mut self, duration_s: f64) {
        for _ in 0..(duration_s / DT_S).round() as usize {
            let w = self.wind_at(self.t_s);
            self.plume.step(DT_S, w);
            self.t_s += DT_S;
        }
    }

    /// Heading the smoke travels toward (the mean wind), rad ENU.
    fn downwind(&self) -> f64 {
        let w = self.wind_at(self.t_s);
        w[1].atan2(w[0])
    }

    /// Centre of a random puff of age in `ages` (any puff if none is).
    fn puff(&self, rng: &mut Rng, ages: (f64, f64)) -> [f64; 3] {
        let puffs = self.plume.puffs();
        let young: Vec<_> = puffs.iter().filter(|p| p.age_s >= ages.0 && p.age_s <= ages.1).collect();
        let pick = |n: usize, rng: &mut Rng| ((rng.uniform() * n as f64) as usize).min(n.saturating_sub(1));
        if young.is_empty() {
            puffs.get(pick(puffs.len(), rng)).map_or([0.0, 0.0, 2.0], |p| p.pos)
        } else {
            young[pick(young.len(), rng)].pos
        }
    }
}

fn view(rng: &mut Rng, e: &Episode, look: &Look) -> (&'static str, CameraPose) {
    let down = e.downwind();
    let upwind = down + PI;
    let u = rng.uniform();
    if u < 0.35 {
        let t = e.puff(rng, (2.0, 40.0));
        let z = rng.range(20.0, 70.0);
        let pitch = rng.range(-90.0, -60.0);
        let yaw = rng.range(0.0, TAU);
        // Step back along the heading so that the tilted camera still looks at the plume.
        let back = z / (-pitch).to_radians().tan();
        let pos = [t[0] - back * yaw.cos() + rng.range(-20.0, 20.0), t[1] - back * yaw.sin() + rng.range(-20.0, 20.0), z];
        ("top_down", CameraPose::looking(pos, yaw, pitch))
    } else if u < 0.7 {
        // In the plume, where the air around the camera still lets it see at least 1.5–30 m
        // (meteorological visibility 3.912 / (k_ext c)), log-uniform so that the white-out of the
        // dense core, where the tracking drone flies, is a third of these views.
        let t = e.puff(rng, (3.0, 30.0));
        let min_visibility_m = rng.range(1.5f64.ln(), 30f64.ln()).exp();
        let (ss, cs) = (down + FRAC_PI_2).sin_cos();
        for attempt in 0..24 {
            let off = rng.range(-1.0, 1.0) * (1.0 + 0.5 * attempt as f64);
            let pos = [t[0] + off * cs, t[1] + off * ss, (t[2] + rng.range(-2.0, 2.0)).clamp(1.5, 12.0)];
            if visibility_m(&e.plume, look, pos) >= min_visibility_m {
                let yaw = upwind + rng.range(-35f64.to_radians(), 35f64.to_radians());
                return ("inside", CameraPose::looking(pos, yaw, rng.range(-35.0, 0.0)));
            }
        }
        ("inside", CameraPose::looking([t[0] + 12.0 * cs, t[1] + 12.0 * ss, t[2].max(2.0)], upwind, -10.0))
    } else if u < 0.9 {
        let t = e.puff(rng, (3.0, 35.0));
        let d = rng.range(8.0, 40.0);
        let side = if rng.uniform() < 0.5 { 1.0 } else { -1.0 };
        let bearing = down + side * rng.range(20f64.to_radians(), 90f64.to_radians());
        let z = rng.range(2.0, 15.0);
        let pos = [t[0] + d * bearing.cos(), t[1] + d * bearing.sin(), z];
        let mut yaw = (t[1] - pos[1]).atan2(t[0] - pos[0]);
        let mut pitch = -((z - t[2]) / d).atan().to_degrees() + rng.range(-10.0, 10.0);
        if rng.uniform() < 0.25 {
            // Glare: turned toward the sun, which then stands in or near the frame.
            yaw = look.sun_azimuth_deg.to_radians() + rng.range(-0.5, 0.5);
            pitch = rng.range(-10.0, look.sun_elevation_deg.min(30.0));
        }
        ("approach", CameraPose::looking(pos, yaw, pitch.clamp(-60.0, 30.0)))
    } else {
        let t = e.puff(rng, (0.0, 50.0));
        let side = if rng.uniform() < 0.5 { 1.0 } else { -1.0 };
        let bearing = down + side * FRAC_PI_2;
        let d = rng.range(60.0, 150.0);
        let pos = [t[0] + d * bearing.cos(), t[1] + d * bearing.sin(), rng.range(3.0, 40.0)];
        let yaw = bearing + rng.range(-1.0, 1.0);
        ("away", CameraPose::looking(pos, yaw, rng.range(-40.0, 15.0)))
    }
}

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 2 || args.len() > 3 {
        bail!("usage: smoke_dataset OUTPUT_DIR COUNT [SEED]");
    }
    let dir = PathBuf::from(&args[0]);
    let count: usize = args[1].parse().with_context(|| format!("COUNT must be a whole number, got {:?}", args[1]))?;
    let seed: u64 = match args.get(2) {
        Some(s) => s.parse().with_context(|| format!("SEED must be a whole number, got {s:?}"))?,
        None => 0,
    };
    for sub in ["images", "masks"] {
        std::fs::create_dir_all(dir.join(sub)).with_context(|| format!("creating {}", dir.join(sub).display()))?;
    }
    let meta_path = dir.join("frames.jsonl");
    let mut meta = std::io::BufWriter::new(std::fs::File::create(&meta_path).with_context(|| format!("creating {}", meta_path.display()))?);
    let k = CameraParams::default().intrinsics();
    let mut r = Renderer::new(k);
    let (mut rgb, mut mask) = (Vec::new(), Vec::new());
    let mut episode = None;
    let mut rng = Rng::derive(seed, 0);
    for i in 0..count {
        if i % FRAMES_PER_EPISODE == 0 {
            rng = Rng::derive(seed, 1 + (i / FRAMES_PER_EPISODE) as u64);
            episode = Some(Episode::new(&mut rng)?);
        }
        let e = episode.as_mut().context("episode")?;
        if i % FRAMES_PER_EPISODE != 0 {
            e.advance(rng.range(1.0, 5.0));
        }
        let look = if rng.uniform() < DEFAULT_LOOK_SHARE { Look::default() } else { Look::random(&mut rng) };
        let (placed, pose) = view(&mut rng, e, &look);
        let visibility = visibility_m(&e.plume, &look, pose.pos);
        let kind = kind_at(placed, visibility);
        r.render_rgb(&e.plume, &pose, &look, rng.next_u64(), &mut rgb);
        let threshold_kgpm2 = label_optical_depth(kind) / look.extinction_m2pkg;
        r.render_mask(&e.plume, &pose, &k, threshold_kgpm2, &mut mask);
        let name = format!("{i:06}");
        write_png(&dir.join("images").join(format!("{name}.png")), k.width, k.height, &rgb, 3)?;
        write_png(&dir.join("masks").join(format!("{name}.png")), k.width, k.height, &mask, 1)?;
        let smoke = mask.iter().filter(|&&m| m > 0).count() as f64 / mask.len() as f64;
        let line = json!({"name": name, "view": kind, "placed": placed, "smoke_fraction": smoke, "t_s": e.t_s,
            "threshold_kgpm2": threshold_kgpm2, "visibility_m": visibility, "pos": pose.pos, "forward": pose.forward, "episode": e.settings, "look": look});
        writeln!(meta, "{line}")?;
    }
    meta.flush()?;
    println!("{count} frames in {}", dir.display());
    Ok(())
}
