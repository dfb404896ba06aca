//! The randomisable appearance of rendered frames (`render`): sun, exposure, smoke optics, haze,
//! distractor clouds, ground cover and the sensor (noise, blur).
//!
//! `Look::default()` is a plausible clear summer day over a green field with white smoke;
//! `Look::random(&mut rng)` draws a look for dataset generation (domain randomisation), so that a
//! perception model trained on the frames does not learn one sky, one field or one smoke colour.
//! A look is plain data (serde, `deny_unknown_fields`), so a dataset can store the look of each
//! frame beside it and a parameter file can pin one.
//!
//! | field | default | random range | meaning |
//! |---|---|---|---|
//! | `sun_azimuth_deg` | 110 | 0..360 | ENU heading of the sun, degrees from east counter-clockwise (110: north-north-west, behind-left of a drone facing south, i.e. upwind) |
//! | `sun_elevation_deg` | 50 | 12..75 | above the horizon |
//! | `exposure` | 1.0 | 0.65..1.5 (log-uniform) | multiplies scene radiance before the tone curve |
//! | `smoke_albedo` | 0.95 | white 0.85..0.98, grey 0.45..0.85, dark 0.12..0.45 | single-scattering albedo |
//! | `smoke_tint` | [1, 1, 1] | ±6 % per channel, warm bias for dark smoke | colour of the scattered light |
//! | `extinction_m2pkg` | 4000 | 2000..8000 (log-uniform) | mass extinction coefficient k_ext, m²/kg (4 m²/g: white smoke-grenade smoke) |
//! | `phase_g` | 0.45 | 0.2..0.7 | Henyey–Greenstein asymmetry (forward scattering of µm particles) |
//! | `self_shadow` | 0.6 | 0.3..2.0 | how much the dense core shadows itself from the sun (see `render` docs) |
//! | `haze_per_km` | 0.2 | 0.05..1.2 (log-uniform) | air extinction, 1/km (visibility ≈ 3.9 / haze: 20 km by default) |
//! | `cloud_cover` | 0.15 | 0..0.75 | fraction of sky with distractor clouds |
//! | `ground` | green_field | any | ground cover |
//! | `ground_tint` | [1, 1, 1] | ±15 % per channel | multiplies the ground colour |
//! | `ground_scale` | 1.0 | 0.7..1.5 | multiplies the size of the ground pattern |
//! | `noise_sigma` | 1.0 | 0..4 | Gaussian sensor noise, standard deviation in 8-bit levels |
//! | `blur_radius_px` | 0 | 0 (50 %), 1 (35 %), 2 (15 %) | binomial blur radius, px (lens softness, motion) |
//! | `smoke_texture` | 0 | 0 (not drawn) | the smoke's own structure: its column density × (1 + a·n), n a noise fixed in the smoke and carried with it (`render` docs); 0 = smooth puffs, the look the shipped models were trained on |

use crate::rng::Rng;
use serde::{Deserialize, Serialize};

/// Ground cover: picks the palette and patterns of the procedural ground texture.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GroundKind {
    /// Green crops and meadow in a patchwork of fields, some with crop rows.
    #[default]
    GreenField,
    /// Dry yellow-brown grass.
    DryGrass,
    /// Ploughed bare soil with furrows.
    BareSoil,
    /// Bright concrete (an airfield apron): glare and low contrast against white smoke.
    Concrete,
    /// Snow: the hardest background for white smoke.
    Snow,
}

impl GroundKind {
    pub const ALL: [GroundKind; 5] = [GroundKind::GreenField, GroundKind::DryGrass, GroundKind::BareSoil, GroundKind::Concrete, GroundKind::Snow];
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Look {
    pub sun_azimuth_deg: f64,
    pub sun_elevation_deg: f64,
    pub exposure: f64,
    pub smoke_albedo: f64,
    pub smoke_tint: [f64; 3],
    pub extinction_m2pkg: f64,
    pub phase_g: f64,
    pub self_shadow: f64,
    pub haze_per_km: f64,
    pub cloud_cover: f64,
    pub ground: GroundKind,
    pub ground_tint: [f64; 3],
    pub ground_scale: f64,
    pub noise_sigma: f64,
    pub blur_radius_px: u32,
    pub smoke_texture: f64,
}

/// Default mass extinction coefficient of the smoke, m²/kg: white (zinc-chloride / oil-fog)
/// screening smokes measure 3–5 m²/g in the visible.
pub const DEFAULT_EXTINCTION_M2PKG: f64 = 4000.0;

/// Largest blur radius the renderer implements (binomial kernels of width 3 and 5).
pub const MAX_BLUR_RADIUS_PX: u32 = 2;

impl Default for Look {
    fn default() -> Self {
        Look {
            sun_azimuth_deg: 110.0,
            sun_elevation_deg: 50.0,
            exposure: 1.0,
            smoke_albedo: 0.95,
            smoke_tint: [1.0, 1.0, 1.0],
            extinction_m2pkg: DEFAULT_EXTINCTION_M2PKG,
            phase_g: 0.45,
            self_shadow: 0.6,
            haze_per_km: 0.2,
            cloud_cover: 0.15,
            ground: GroundKind::GreenField,
            ground_tint: [1.0, 1.0, 1.0],
            ground_scale: 1.0,
            noise_sigma: 1.0,
            blur_radius_px: 0,
            smoke_texture: 0.0,
        }
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum LookError {
    #[error("look.{name} must be {expect}, got {value:?}")]
    Invalid { name: &'static str, expect: &'static str, value: Vec<f64> },
}

fn check(name: &'static str, expect: &'static str, ok: bool, value: &[f64]) -> Result<(), LookError> {
    if ok && value.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(LookError::Invalid { name, expect, value: value.to_vec() })
    }
}

fn log_uniform(rng: &mut Rng, lo: f64, hi: f64) -> f64 {
    (rng.range(lo.ln(), hi.ln())).exp()
}

impl Look {
    /// Checks a look that came from outside (a parameter file, a dataset); the renderer itself
    /// clamps what it reads, so an unchecked look renders oddly but never panics.
    pub fn validate(&self) -> Result<(), LookError> {
        check("sun_azimuth_deg", "finite", true, &[self.sun_azimuth_deg])?;
        check("sun_elevation_deg", "in [-10, 90]", (-10.0..=90.0).contains(&self.sun_elevation_deg), &[self.sun_elevation_deg])?;
        check("exposure", "in (0, 20]", self.exposure > 0.0 && self.exposure <= 20.0, &[self.exposure])?;
        check("smoke_albedo", "in [0, 1]", (0.0..=1.0).contains(&self.smoke_albedo), &[self.smoke_albedo])?;
        check("smoke_tint", "3 values in [0, 2]", self.smoke_tint.iter().all(|v| (0.0..=2.0).contains(v)), &self.smoke_tint)?;
        check("extinction_m2pkg", "in (0, 1e5]", self.extinction_m2pkg > 0.0 && self.extinction_m2pkg <= 1e5, &[self.extinction_m2pkg])?;
        check("phase_g", "in (-1, 1)", self.phase_g > -1.0 && self.phase_g < 1.0, &[self.phase_g])?;
        check("self_shadow", "in [0, 20]", (0.0..=20.0).contains(&self.self_shadow), &[self.self_shadow])?;
        check("haze_per_km", "in [0, 50]", (0.0..=50.0).contains(&self.haze_per_km), &[self.haze_per_km])?;
        check("cloud_cover", "in [0, 1]", (0.0..=1.0).contains(&self.cloud_cover), &[self.cloud_cover])?;
        check("ground_tint", "3 values in [0, 3]", self.ground_tint.iter().all(|v| (0.0..=3.0).contains(v)), &self.ground_tint)?;
        check("ground_scale", "in [0.05, 20]", (0.05..=20.0).contains(&self.ground_scale), &[self.ground_scale])?;
        check("noise_sigma", "in [0, 64]", (0.0..=64.0).contains(&self.noise_sigma), &[self.noise_sigma])?;
        check("blur_radius_px", "0, 1 or 2", self.blur_radius_px <= MAX_BLUR_RADIUS_PX, &[self.blur_radius_px as f64])?;
        check("smoke_texture", "in [0, 1]", (0.0..=1.0).contains(&self.smoke_texture), &[self.smoke_texture])?;
        Ok(())
    }

    /// A random look for dataset generation; the ranges are in the module table. Deterministic in
    /// the generator's state.
    pub fn random(rng: &mut Rng) -> Look {
        let sun_azimuth_deg = rng.range(0.0, 360.0);
        let sun_elevation_deg = rng.range(12.0, 75.0);
        let exposure = log_uniform(rng, 0.65, 1.5);
        let class = rng.uniform();
        let (smoke_albedo, warm) = if class < 0.6 {
            (rng.range(0.85, 0.98), 0.0)
        } else if class < 0.9 {
            (rng.range(0.45, 0.85), rng.range(0.0, 0.04))
        } else {
            (rng.range(0.12, 0.45), rng.range(0.0, 0.1))
        };
        let mut smoke_tint = [0.0; 3];
        for (i, t) in smoke_tint.iter_mut().enumerate() {
            // warm smoke: more red, less blue
            let bias = warm * (1.0 - i as f64);
            *t = (1.0 + bias + rng.range(-0.06, 0.06)).clamp(0.0, 2.0);
        }
        let extinction_m2pkg = DEFAULT_EXTINCTION_M2PKG * log_uniform(rng, 0.5, 2.0);
        let phase_g = rng.range(0.2, 0.7);
        let self_shadow = rng.range(0.3, 2.0);
        let haze_per_km = log_uniform(rng, 0.05, 1.2);
        let cloud_cover = rng.range(0.0, 0.75);
        // weights: green 0.3, dry grass 0.25, soil 0.2, concrete 0.15, snow 0.1
        let g = rng.uniform();
        let ground = if g < 0.3 {
            GroundKind::GreenField
        } else if g < 0.55 {
            GroundKind::DryGrass
        } else if g < 0.75 {
            GroundKind::BareSoil
        } else if g < 0.9 {
            GroundKind::Concrete
        } else {
            GroundKind::Snow
        };
        let ground_tint = [0, 1, 2].map(|_| rng.range(0.85, 1.15));
        let ground_scale = rng.range(0.7, 1.5);
        let noise_sigma = rng.range(0.0, 4.0);
        let b = rng.uniform();
        let blur_radius_px = if b < 0.5 {
            0
        } else if b < 0.85 {
            1
        } else {
            2
        };
        Look {
            sun_azimuth_deg,
            sun_elevation_deg,
            exposure,
            smoke_albedo,
            smoke_tint,
            extinction_m2pkg,
            phase_g,
            self_shadow,
            haze_per_km,
            cloud_cover,
            ground,
            ground_tint,
            ground_scale,
            noise_sigma,
            blur_radius_px,
            // not drawn: the datasets stay what the shipped perception model was trained on
            smoke_texture: 0.0,
        }
    }

    /// Unit vector toward the sun, ENU.
    pub fn sun_dir(&self) -> [f64; 3] {
        let (sa, ca) = self.sun_azimuth_deg.to_radians().sin_cos();
        let (se, ce) = self.sun_elevation_deg.to_radians().sin_cos();
        [ce * ca, ce * sa, se]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_and_random_looks_are_valid_and_deterministic() {
        assert_eq!(Look::default().validate(), Ok(()));
        let mut a = Rng::new(5);
        let mut b = Rng::new(5);
        let mut kinds = std::collections::BTreeSet::new();
        for _ in 0..200 {
            let l = Look::random(&mut a);
            assert_eq!(l, Look::random(&mut b));
            assert_eq!(l.validate(), Ok(()), "{l:?}");
            kinds.insert(l.ground as u8);
        }
        assert_eq!(kinds.len(), GroundKind::ALL.len());
        let s = Look::default().sun_dir();
        assert!(((s[0] * s[0] + s[1] * s[1] + s[2] * s[2]).sqrt() - 1.0).abs() < 1e-12 && s[2] > 0.7);
    }

    #[test]
    fn look_round_trips_through_json_and_rejects_unknown_keys() {
        let l = Look::random(&mut Rng::new(9));
        let j = serde_json::to_string(&l).unwrap();
        let back: Look = serde_json::from_str(&j).unwrap();
        // serde_json's default float parser may be off by an ulp: compare within 1e-12
        fn close(a: &serde_json::Value, b: &serde_json::Value) -> bool {
            match (a, b) {
                (serde_json::Value::Number(x), serde_json::Value::Number(y)) => {
                    let (x, y) = (x.as_f64().unwrap_or(f64::NAN), y.as_f64().unwrap_or(f64::NAN));
                    (x - y).abs() <= 1e-12 * x.abs().max(1.0)
                }
                (serde_json::Value::Array(x), serde_json::Value::Array(y)) => x.len() == y.len() && x.iter().zip(y).all(|(p, q)| close(p, q)),
                (serde_json::Value::Object(x), serde_json::Value::Object(y)) => {
                    x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| close(v, w)))
                }
                _ => a == b,
            }
        }
        assert!(close(&serde_json::to_value(&l).unwrap(), &serde_json::to_value(&back).unwrap()), "{l:?} vs {back:?}");
        assert!(serde_json::from_str::<Look>(r#"{"exposure": 1.0, "exposur": 2.0}"#).is_err());
        let partial: Look = serde_json::from_str(r#"{"ground": "snow"}"#).unwrap();
        assert_eq!(partial.ground, GroundKind::Snow);
        assert_eq!(partial.exposure, 1.0);
    }
}
