//! Filament (puff) dispersion model of a smoke plume, after Farrell et al. 2002 ("Filament-based
//! atmospheric dispersion model to achieve short time-scale structure of odor plumes", Environmental
//! Fluid Mechanics 2) — the model GADEN also uses.
//!
//! Puffs are released at the source at a fixed rate, each carrying an equal share of the emitted
//! smoke mass. A puff is an isotropic Gaussian whose variance grows linearly with age
//! (σ² = σ0² + γ·age). Its centre moves with
//! - the scenario wind (spatially uniform, see `wind`),
//! - a *meander* velocity shared by all puffs: an Ornstein–Uhlenbeck (coloured-noise) process per axis,
//!   which bends the whole plume into the sinuous shape of an instantaneous plume,
//! - a *relative-dispersion* velocity per puff: an independent OU process, which spreads the puffs
//!   about the plume's centre line (Farrell's "centre-relative dispersion").
//!
//! The ground (z = 0) reflects: puff centres bounce and the concentration adds the image puff, so the
//! mass above ground is conserved. Puffs older than the lifetime are removed.
//!
//! Constants and where they come from (all parameters, `plume.*` in `params/sim.yaml`):
//!
//! | parameter | default | source |
//! |---|---|---|
//! | `release_rate_hz` | 10 | Farrell et al. 2002 used 10 puffs/s; at 4.5 m/s neighbours are 0.45 m apart, less than σ0, so the plume renders continuous |
//! | `sigma0_m` | 0.5 | a smoke source (grenade/fire pan) about 1 m across; GADEN's 1.5 cm is for a lab odour source |
//! | `growth_m2ps` (γ) | 0.28 | instantaneous puff radius ≈ 2.5 m at 100 m downwind (22 s at 4.5 m/s): a third of the Pasquill–Gifford class D time-averaged σ_y there, the instantaneous/averaged ratio of meandering-plume measurements (Gifford 1959) |
//! | `lifetime_s` | 50 | a plume ≈ 225 m long at 4.5 m/s ("tens to a few hundred metres") |
//! | `source_kgps` | 0.05 | a large smoke grenade (≈ 3 kg of smoke over a minute) |
//! | `meander.sigma_mps` | [0.35, 0.10, 0.22] | turbulence intensity ≈ 8 % crosswind, 5 % vertical of 4.5 m/s, in the neutral surface layer's ratio σ_w/σ_v ≈ 1.25 u*/1.9 u* ≈ 0.65 (Panofsky & Dutton 1984); with the rest this puts the time-averaged σ_y and σ_z about the centreline at 0.8–1.3 × Briggs rural class D at 25, 50, 100 and 200 m (tested) |
//! | `meander.tau_s` | 30 | Lagrangian time scale of the large eddies near the surface, O(10–100 s); 30 s keeps the vertical spread growing nearly linearly with distance out to 200 m, as class D's σ_z does |
//! | `relative.sigma_mps` | [0.25, 0.25, 0.10] | small-eddy velocity spread between puffs |
//! | `relative.tau_s` | 2 | small-eddy time scale |

use crate::rng::Rng;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Turbulence {
    /// Standard deviation of the OU velocity per axis `[x, y, z]`, m/s.
    pub sigma_mps: Vec<f64>,
    /// Correlation time of the OU process, s.
    pub tau_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlumeParams {
    /// Source position, ENU metres from home.
    pub source_m: Vec<f64>,
    pub release_rate_hz: f64,
    pub sigma0_m: f64,
    pub growth_m2ps: f64,
    pub lifetime_s: f64,
    pub source_kgps: f64,
    pub meander: Turbulence,
    pub relative: Turbulence,
}

impl Default for PlumeParams {
    fn default() -> Self {
        PlumeParams {
            source_m: vec![0.0, 0.0, 2.0],
            release_rate_hz: 10.0,
            sigma0_m: 0.5,
            growth_m2ps: 0.28,
            lifetime_s: 50.0,
            source_kgps: 0.05,
            meander: Turbulence { sigma_mps: vec![0.35, 0.10, 0.22], tau_s: 30.0 },
            relative: Turbulence { sigma_mps: vec![0.25, 0.25, 0.10], tau_s: 2.0 },
        }
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PlumeError {
    #[error("plume.{name} must be {expect}, got {value:?}")]
    Invalid { name: &'static str, expect: &'static str, value: Vec<f64> },
}

fn check(name: &'static str, expect: &'static str, ok: bool, value: &[f64]) -> Result<(), PlumeError> {
    if ok && value.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(PlumeError::Invalid { name, expect, value: value.to_vec() })
    }
}

impl PlumeParams {
    pub fn validate(&self) -> Result<(), PlumeError> {
        check("source_m", "3 values [x, y, z] with z >= 0", self.source_m.len() == 3 && self.source_m[2] >= 0.0, &self.source_m)?;
        check("release_rate_hz", "in (0, 1000]", self.release_rate_hz > 0.0 && self.release_rate_hz <= 1000.0, &[self.release_rate_hz])?;
        check("sigma0_m", "> 0", self.sigma0_m > 0.0, &[self.sigma0_m])?;
        check("growth_m2ps", ">= 0", self.growth_m2ps >= 0.0, &[self.growth_m2ps])?;
        check("lifetime_s", "in (0, 3600]", self.lifetime_s > 0.0 && self.lifetime_s <= 3600.0, &[self.lifetime_s])?;
        check("source_kgps", "> 0", self.source_kgps > 0.0, &[self.source_kgps])?;
        for (name, t) in [("meander.sigma_mps", &self.meander), ("relative.sigma_mps", &self.relative)] {
            check(name, "3 values >= 0", t.sigma_mps.len() == 3 && t.sigma_mps.iter().all(|s| *s >= 0.0), &t.sigma_mps)?;
        }
        check("meander.tau_s", "> 0", self.meander.tau_s > 0.0, &[self.meander.tau_s])?;
        check("relative.tau_s", "> 0", self.relative.tau_s > 0.0, &[self.relative.tau_s])?;
        Ok(())
    }
}

/// One Gaussian puff of smoke.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Puff {
    /// Centre, ENU metres.
    pub pos: [f64; 3],
    /// Variance of the Gaussian, m².
    pub sigma2: f64,
    /// Smoke mass, kg.
    pub mass_kg: f64,
    pub age_s: f64,
    /// Relative-dispersion velocity (the puff's own OU state), m/s.
    rel_mps: [f64; 3],
}

impl Puff {
    pub fn sigma(&self) -> f64 {
        self.sigma2.sqrt()
    }
}

const INV_SQRT_2PI3: f64 = 0.063_493_635_934_240_97; // (2π)^(-3/2)

/// Error function, Abramowitz & Stegun 7.1.26 (|error| < 1.5e-7).
pub fn erf(x: f64) -> f64 {
    let s = x.signum();
    let x = x.abs();
    let t = 1.0 / (1.0 + 0.327_591_1 * x);
    let y = 1.0 - (((((1.061_405_429 * t - 1.453_152_027) * t) + 1.421_413_741) * t - 0.284_496_736) * t + 0.254_829_592) * t * (-x * x).exp();
    s * y
}

/// Ornstein–Uhlenbeck step: exact discretisation, stationary standard deviation `sigma`.
fn ou_step(x: f64, sigma: f64, tau: f64, dt: f64, rng: &mut Rng) -> f64 {
    let a = (-dt / tau).exp();
    x * a + sigma * (1.0 - a * a).sqrt() * rng.normal()
}

#[derive(Debug, Clone)]
pub struct Plume {
    p: PlumeParams,
    source: [f64; 3],
    puffs: Vec<Puff>,
    meander: [f64; 3],
    /// How far the coherent advection (wind + meander) has carried the smoke, m.
    drift_m: [f64; 3],
    rng: Rng,
    /// Fraction of a puff owed to the next step (keeps the release rate exact for any dt).
    release_debt: f64,
    released: u64,
    expired: u64,
}

impl Plume {
    pub fn new(p: &PlumeParams, seed: u64) -> Result<Plume, PlumeError> {
        p.validate()?;
        let mut rng = Rng::derive(seed, 0x504c_554d);
        let meander = [0, 1, 2].map(|i| p.meander.sigma_mps[i] * rng.normal());
        Ok(Plume {
            p: p.clone(),
            source: [p.source_m[0], p.source_m[1], p.source_m[2]],
            puffs: Vec::with_capacity((p.release_rate_hz * p.lifetime_s) as usize + 16),
            meander,
            drift_m: [0.0; 3],
            rng,
            release_debt: 0.0,
            released: 0,
            expired: 0,
        })
    }

    pub fn params(&self) -> &PlumeParams {
        &self.p
    }
    pub fn source(&self) -> [f64; 3] {
        self.source
    }
    pub fn puffs(&self) -> &[Puff] {
        &self.puffs
    }
    /// Puffs released so far, and puffs removed at the end of their lifetime.
    pub fn counts(&self) -> (u64, u64) {
        (self.released, self.expired)
    }
    /// How far the plume's coherent advection (the wind plus the meander, what every puff shares)
    /// has carried the smoke since the plume was made, m: the renderer's smoke texture moves with it.
    pub fn drift_m(&self) -> [f64; 3] {
        self.drift_m
    }

    /// Current meander velocity, m/s.
    pub fn meander(&self) -> [f64; 3] {
        self.meander
    }
    pub fn puff_mass_kg(&self) -> f64 {
        self.p.source_kgps / self.p.release_rate_hz
    }

    /// Advance by `dt_s` under the wind `wind_mps` (the scenario wind at this step).
    pub fn step(&mut self, dt_s: f64, wind_mps: [f64; 3]) {
        if !(dt_s > 0.0) {
            return;
        }
        for i in 0..3 {
            self.meander[i] = ou_step(self.meander[i], self.p.meander.sigma_mps[i], self.p.meander.tau_s, dt_s, &mut self.rng);
        }
        let adv = [wind_mps[0] + self.meander[0], wind_mps[1] + self.meander[1], wind_mps[2] + self.meander[2]];
        for (d, a) in self.drift_m.iter_mut().zip(adv) {
            *d += a * dt_s;
        }
        let (rel, tau) = (&self.p.relative.sigma_mps, self.p.relative.tau_s);
        for puff in &mut self.puffs {
            for i in 0..3 {
                puff.rel_mps[i] = ou_step(puff.rel_mps[i], rel[i], tau, dt_s, &mut self.rng);
                puff.pos[i] += (adv[i] + puff.rel_mps[i]) * dt_s;
            }
            if puff.pos[2] < 0.0 {
                puff.pos[2] = -puff.pos[2];
                puff.rel_mps[2] = -puff.rel_mps[2];
            }
            puff.age_s += dt_s;
            puff.sigma2 = self.p.sigma0_m * self.p.sigma0_m + self.p.growth_m2ps * puff.age_s;
        }
        let before = self.puffs.len();
        let lifetime = self.p.lifetime_s;
        self.puffs.retain(|p| p.age_s <= lifetime);
        self.expired += (before - self.puffs.len()) as u64;

        // Release: each new puff is placed as if it had left the source at its exact release time
        // inside this step, so a coarse dt does not bunch puffs at the source.
        self.release_debt += self.p.release_rate_hz * dt_s;
        let n = self.release_debt.floor() as u64;
        self.release_debt -= n as f64;
        let mass = self.puff_mass_kg();
        for k in 0..n {
            let age = dt_s * (k as f64 + 0.5) / n as f64;
            let rel = [0, 1, 2].map(|i| rel[i] * self.rng.normal());
            let mut pos = [0.0; 3];
            for i in 0..3 {
                pos[i] = self.source[i] + (adv[i] + rel[i]) * age;
            }
            pos[2] = pos[2].abs();
            self.puffs.push(Puff { pos, sigma2: self.p.sigma0_m * self.p.sigma0_m + self.p.growth_m2ps * age, mass_kg: mass, age_s: age, rel_mps: rel });
            self.released += 1;
        }
    }

    /// Smoke concentration at `p` (ENU m), kg/m³, including the ground-reflected image of each puff.
    pub fn concentration(&self, p: [f64; 3]) -> f64 {
        let mut c = 0.0;
        for puff in &self.puffs {
            let s2 = puff.sigma2;
            let k = puff.mass_kg * INV_SQRT_2PI3 / (s2 * s2.sqrt());
            let dx = p[0] - puff.pos[0];
            let dy = p[1] - puff.pos[1];
            let dh = dx * dx + dy * dy;
            let dz = p[2] - puff.pos[2];
            let dzi = p[2] + puff.pos[2];
            c += k * ((-(dh + dz * dz) / (2.0 * s2)).exp() + (-(dh + dzi * dzi) / (2.0 * s2)).exp());
        }
        c
    }

    /// Vertical column density ∫ c dz over z ≥ 0 at the horizontal point (x, y), kg/m²: each puff
    /// with its ground image gives m/(2πσ²)·exp(−r_h²/(2σ²)), `r_h` its horizontal distance
    /// (the observer's quantity; [`Plume::column_density`] along a vertical ray from the ground).
    pub fn vertical_column_density(&self, x: f64, y: f64) -> f64 {
        self.puffs
            .iter()
            .map(|p| {
                let r2 = (p.pos[0] - x).powi(2) + (p.pos[1] - y).powi(2);
                p.mass_kg / (std::f64::consts::TAU * p.sigma2) * (-r2 / (2.0 * p.sigma2)).exp()
            })
            .sum()
    }

    /// Column density ∫ c ds along the ray `origin + s·dir` for s in [0, s_max], kg/m²
    /// (`dir` need not be normalised; `s` is in metres along the normalised direction).
    pub fn column_density(&self, origin: [f64; 3], dir: [f64; 3], s_max: f64) -> f64 {
        let n = (dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]).sqrt();
        if !(n > 0.0) {
            return 0.0;
        }
        let d = [dir[0] / n, dir[1] / n, dir[2] / n];
        let mut total = 0.0;
        for puff in &self.puffs {
            for image in [false, true] {
                let c = [puff.pos[0], puff.pos[1], if image { -puff.pos[2] } else { puff.pos[2] }];
                total += puff_column(c, puff.sigma2, puff.mass_kg, origin, d, s_max);
            }
        }
        total
    }
}

/// Line integral of one Gaussian puff (centre `c`, variance `s2`, mass `m`) along the unit ray
/// `o + s·d`, s in [0, s_max].
pub fn puff_column(c: [f64; 3], s2: f64, m: f64, o: [f64; 3], d: [f64; 3], s_max: f64) -> f64 {
    let r = [c[0] - o[0], c[1] - o[1], c[2] - o[2]];
    let sc = r[0] * d[0] + r[1] * d[1] + r[2] * d[2];
    let perp2 = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2] - sc * sc).max(0.0);
    let sigma = s2.sqrt();
    let along = 0.5 * (erf((s_max - sc) / (std::f64::consts::SQRT_2 * sigma)) - erf(-sc / (std::f64::consts::SQRT_2 * sigma)));
    m / (std::f64::consts::TAU * s2) * (-perp2 / (2.0 * s2)).exp() * along
}

#[cfg(test)]
mod tests {
    use super::*;

    fn steady(seed: u64, seconds: f64, dt: f64) -> Plume {
        let mut p = Plume::new(&PlumeParams::default(), seed).unwrap();
        let steps = (seconds / dt).round() as usize;
        for _ in 0..steps {
            p.step(dt, [0.0, 4.5, 0.0]);
        }
        p
    }

    #[test]
    fn puff_count_is_conserved_and_rate_exact() {
        for dt in [0.01, 0.033, 0.1, 0.25] {
            let p = steady(3, 100.0, dt);
            let (released, expired) = p.counts();
            assert_eq!(released, expired + p.puffs().len() as u64, "dt {dt}");
            assert!((released as f64 - 1000.0).abs() <= 1.0, "dt {dt}: released {released}");
            assert!(p.puffs().iter().all(|q| q.age_s <= 50.0 && q.pos[2] >= 0.0));
        }
    }

    #[test]
    fn mass_above_ground_is_conserved() {
        // One puff near the ground: the integral of the concentration over z >= 0 is its mass.
        let mut p = Plume::new(&PlumeParams::default(), 1).unwrap();
        p.puffs.push(Puff { pos: [0.0, 0.0, 0.5], sigma2: 1.0, mass_kg: 2.0, age_s: 0.0, rel_mps: [0.0; 3] });
        let h = 0.1;
        let mut sum = 0.0;
        for i in -60..60 {
            for j in -60..60 {
                for k in 0..70 {
                    let q = [(i as f64 + 0.5) * h, (j as f64 + 0.5) * h, (k as f64 + 0.5) * h];
                    sum += p.concentration(q) * h * h * h;
                }
            }
        }
        assert!((sum - 2.0).abs() < 0.01, "mass {sum}");
        // The column through the puff matches the analytic 1-D integral of the concentration.
        let col = p.column_density([0.0, -10.0, 0.5], [0.0, 1.0, 0.0], 20.0);
        let mut num = 0.0;
        for s in 0..20000 {
            num += p.concentration([0.0, -10.0 + (s as f64 + 0.5) * 1e-3, 0.5]) * 1e-3;
        }
        assert!((col - num).abs() < 1e-6 * num.max(1.0), "{col} vs {num}");
    }

    #[test]
    fn same_seed_same_plume() {
        let a = steady(42, 30.0, 0.05);
        let b = steady(42, 30.0, 0.05);
        let c = steady(43, 30.0, 0.05);
        assert_eq!(a.puffs(), b.puffs());
        assert_ne!(a.puffs(), c.puffs());
    }

    /// Briggs (1973) rural class D, the neutral day (DESIGN §3): σ_y, σ_z in metres at `x` m downwind.
    fn briggs_d(x: f64) -> (f64, f64) {
        (0.08 * x / (1.0 + 0.0001 * x).sqrt(), 0.06 * x / (1.0 + 0.0015 * x).sqrt())
    }

    /// Time-averaged crosswind and vertical spread of the smoke mass `x_m` ± 5 m downwind, about the
    /// plume's time-averaged centreline there (the mean position of that smoke), each puff counting
    /// its centre's offset and its own variance. The source is raised 300 m so that the ground does
    /// not fold the vertical spread: what is measured is the model's dispersion parameter, the σ_z
    /// of the Gaussian-plume formula (whose ground image is added separately, as plume.rs does).
    fn averaged_spread(p: &PlumeParams, x_m: &[f64], seed: u64) -> Vec<(f64, f64)> {
        let p = PlumeParams { source_m: vec![0.0, 0.0, 300.0], ..p.clone() };
        let mut plume = Plume::new(&p, seed).unwrap();
        let mut acc = vec![[0.0f64; 6]; x_m.len()];
        for step in 0..(p.lifetime_s / 0.1) as usize + 80_000 {
            plume.step(0.1, [0.0, 4.5, 0.0]);
            if step < (p.lifetime_s / 0.1) as usize || step % 10 != 0 {
                continue;
            }
            for q in plume.puffs() {
                for (k, &x) in x_m.iter().enumerate() {
                    if (q.pos[1] - x).abs() < 5.0 {
                        let a = &mut acc[k];
                        a[0] += q.pos[0];
                        a[1] += q.pos[0] * q.pos[0] + q.sigma2;
                        a[2] += q.pos[2];
                        a[3] += q.pos[2] * q.pos[2] + q.sigma2;
                        a[4] += 1.0;
                    }
                }
            }
        }
        acc.iter()
            .map(|a| {
                let (mx, mz) = (a[0] / a[4], a[2] / a[4]);
                ((a[1] / a[4] - mx * mx).sqrt(), (a[3] / a[4] - mz * mz).sqrt())
            })
            .collect()
    }

    #[test]
    fn time_averaged_spread_is_pasquill_gifford_class_d() {
        // 8000 s of plume: the meander's 30 s time scale gives ~130 independent swings, a few per
        // cent of sampling error on each spread
        let xs = [25.0, 50.0, 100.0, 200.0];
        let got = averaged_spread(&PlumeParams::default(), &xs, 11);
        for (&x, &(sy, sz)) in xs.iter().zip(&got) {
            let (by, bz) = briggs_d(x);
            eprintln!("x {x:5.0} m: sigma_y {sy:6.2} m ({:.2} x class D {by:.2}), sigma_z {sz:6.2} m ({:.2} x class D {bz:.2})", sy / by, sz / bz);
        }
        for (&x, &(sy, sz)) in xs.iter().zip(&got) {
            let (by, bz) = briggs_d(x);
            assert!((0.7..=1.4).contains(&(sy / by)), "x {x}: sigma_y {sy:.2} is {:.2} x class D ({by:.2})", sy / by);
            assert!((0.7..=1.4).contains(&(sz / bz)), "x {x}: sigma_z {sz:.2} is {:.2} x class D ({bz:.2})", sz / bz);
        }
    }
}
