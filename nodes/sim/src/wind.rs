//! Wind as a function of time: a constant, plus sinusoids per axis, plus a piecewise-linear time
//! series. The paper's four scenarios (DESIGN §3) are a constant and sinusoids; gusts and direction
//! steps are written as a series (two points at the same time make a step).
//!
//! Frame: ENU with the paper's naming — streamwise `y` (north), crosswind `x` (east), vertical `z`.
//! The wind is spatially uniform, as AirSim's global wind setting (`simSetWind`) that drives the
//! paper's Unreal Engine smoke is; turbulence (meander and relative dispersion) is added by the
//! plume model, not here.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WindSeries {
    /// Sample times, seconds, non-decreasing; equal neighbours make a step.
    pub t_s: Vec<f64>,
    pub x_mps: Vec<f64>,
    pub y_mps: Vec<f64>,
    pub z_mps: Vec<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WindParams {
    /// Constant part `[x, y, z]`, m/s. The paper's scenarios all have 4.5 m/s along +y.
    pub base_mps: Vec<f64>,
    /// Sinusoids on x, as flat triples `[amplitude_mps, frequency_hz, phase_rad, ...]`:
    /// `a * sin(2*pi*f*t + phase)`. UL is `[1.35, 0.01, 0.0]` (1.35 sin(0.02 pi t)).
    pub sine_x: Vec<f64>,
    pub sine_y: Vec<f64>,
    pub sine_z: Vec<f64>,
    /// Added to the rest; before the first sample the first value holds, after the last the last.
    pub series: WindSeries,
}

impl Default for WindParams {
    fn default() -> Self {
        WindParams { base_mps: vec![0.0, 4.5, 0.0], sine_x: vec![], sine_y: vec![], sine_z: vec![], series: WindSeries::default() }
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum WindError {
    #[error("wind.base_mps must have 3 values [x, y, z], got {0}")]
    BaseLength(usize),
    #[error("wind.{axis} must be triples [amplitude_mps, frequency_hz, phase_rad, ...], got {len} values")]
    SineLength { axis: &'static str, len: usize },
    #[error("wind.{axis}: frequency {f} Hz must be finite and >= 0")]
    SineFrequency { axis: &'static str, f: f64 },
    #[error("wind.series: t_s has {t} samples but {axis} has {n}")]
    SeriesLength { axis: &'static str, t: usize, n: usize },
    #[error("wind.series.t_s must be non-decreasing (sample {index}: {value} after {previous})")]
    SeriesOrder { index: usize, value: f64, previous: f64 },
    #[error("wind.{0} contains a value that is not finite")]
    NotFinite(&'static str),
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Sine {
    amplitude: f64,
    omega: f64,
    phase: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct WindModel {
    base: [f64; 3],
    sines: [Vec<Sine>; 3],
    series_t: Vec<f64>,
    series_v: Vec<[f64; 3]>,
}

fn finite(name: &'static str, v: &[f64]) -> Result<(), WindError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(WindError::NotFinite(name))
    }
}

fn sines(axis: &'static str, v: &[f64]) -> Result<Vec<Sine>, WindError> {
    finite(axis, v)?;
    if !v.len().is_multiple_of(3) {
        return Err(WindError::SineLength { axis, len: v.len() });
    }
    v.chunks(3)
        .map(|c| {
            if c[1] < 0.0 {
                return Err(WindError::SineFrequency { axis, f: c[1] });
            }
            Ok(Sine { amplitude: c[0], omega: std::f64::consts::TAU * c[1], phase: c[2] })
        })
        .collect()
}

impl WindModel {
    pub fn new(p: &WindParams) -> Result<WindModel, WindError> {
        finite("base_mps", &p.base_mps)?;
        if p.base_mps.len() != 3 {
            return Err(WindError::BaseLength(p.base_mps.len()));
        }
        let s = &p.series;
        finite("series.t_s", &s.t_s)?;
        for (axis, v) in [("series.x_mps", &s.x_mps), ("series.y_mps", &s.y_mps), ("series.z_mps", &s.z_mps)] {
            finite(axis, v)?;
            if !(v.is_empty() || v.len() == s.t_s.len()) {
                return Err(WindError::SeriesLength { axis, t: s.t_s.len(), n: v.len() });
            }
        }
        for i in 1..s.t_s.len() {
            if s.t_s[i] < s.t_s[i - 1] {
                return Err(WindError::SeriesOrder { index: i, value: s.t_s[i], previous: s.t_s[i - 1] });
            }
        }
        let get = |v: &Vec<f64>, i: usize| if v.is_empty() { 0.0 } else { v[i] };
        let series_v = (0..s.t_s.len()).map(|i| [get(&s.x_mps, i), get(&s.y_mps, i), get(&s.z_mps, i)]).collect();
        Ok(WindModel {
            base: [p.base_mps[0], p.base_mps[1], p.base_mps[2]],
            sines: [sines("sine_x", &p.sine_x)?, sines("sine_y", &p.sine_y)?, sines("sine_z", &p.sine_z)?],
            series_t: s.t_s.clone(),
            series_v,
        })
    }

    /// Wind velocity at time `t_s`, m/s, ENU.
    pub fn velocity(&self, t_s: f64) -> [f64; 3] {
        let mut v = self.base;
        for (axis, list) in self.sines.iter().enumerate() {
            for s in list {
                v[axis] += s.amplitude * (s.omega * t_s + s.phase).sin();
            }
        }
        let series = self.series_at(t_s);
        for axis in 0..3 {
            v[axis] += series[axis];
        }
        v
    }

    fn series_at(&self, t: f64) -> [f64; 3] {
        let n = self.series_t.len();
        if n == 0 {
            return [0.0; 3];
        }
        if t <= self.series_t[0] {
            return self.series_v[0];
        }
        if t >= self.series_t[n - 1] {
            return self.series_v[n - 1];
        }
        let i = self.series_t.partition_point(|&x| x <= t);
        let (t0, t1) = (self.series_t[i - 1], self.series_t[i]);
        let (a, b) = (self.series_v[i - 1], self.series_v[i]);
        let f = (t - t0) / (t1 - t0);
        [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2])]
    }

    /// The constant part: the direction the plume's mean axis follows (sinusoids average out).
    pub fn mean_velocity(&self) -> [f64; 3] {
        self.base
    }
}

/// Names of the paper's scenarios, in the order of its Table 1.
pub const SCENARIOS: [&str; 4] = ["S", "UL", "UH", "U3D"];

/// The wind of one of the paper's scenarios (DESIGN §3; frequencies in Hz: 0.02π rad/s = 0.01 Hz):
/// - S: V_y = 4.5
/// - UL: + V_x = 1.35 sin(0.02 π t)
/// - UH: + V_x = 1.95 sin(0.04 π t)
/// - U3D: UH + V_z = 0.3 sin(0.02 π t)
///
/// `params/scenarios/<name>.yaml` hold the same values (a test checks they agree).
pub fn scenario(name: &str) -> Option<WindParams> {
    let base = WindParams::default();
    Some(match name {
        "S" => base,
        "UL" => WindParams { sine_x: vec![1.35, 0.01, 0.0], ..base },
        "UH" => WindParams { sine_x: vec![1.95, 0.02, 0.0], ..base },
        "U3D" => WindParams { sine_x: vec![1.95, 0.02, 0.0], sine_z: vec![0.3, 0.01, 0.0], ..base },
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn paper_scenarios() {
        let m = WindModel::new(&scenario("U3D").unwrap()).unwrap();
        for t in [0.0, 3.3, 12.5, 60.0] {
            let v = m.velocity(t);
            assert!((v[0] - 1.95 * (0.04 * PI * t).sin()).abs() < 1e-12);
            assert_eq!(v[1], 4.5);
            assert!((v[2] - 0.3 * (0.02 * PI * t).sin()).abs() < 1e-12);
        }
    }

    #[test]
    fn series_interpolates_and_steps() {
        let p = WindParams {
            base_mps: vec![0.0, 0.0, 0.0],
            series: WindSeries { t_s: vec![0.0, 10.0, 10.0, 20.0], x_mps: vec![0.0, 2.0, -1.0, -1.0], ..WindSeries::default() },
            ..WindParams::default()
        };
        let m = WindModel::new(&p).unwrap();
        assert_eq!(m.velocity(-5.0)[0], 0.0);
        assert!((m.velocity(5.0)[0] - 1.0).abs() < 1e-12);
        assert_eq!(m.velocity(10.0)[0], -1.0);
        assert_eq!(m.velocity(99.0)[0], -1.0);
    }

    #[test]
    fn bad_wind_is_named() {
        let e = WindModel::new(&WindParams { sine_x: vec![1.0, 0.1], ..WindParams::default() }).unwrap_err();
        assert_eq!(e.to_string(), "wind.sine_x must be triples [amplitude_mps, frequency_hz, phase_rad, ...], got 2 values");
        let p = WindParams { series: WindSeries { t_s: vec![1.0, 0.0], ..WindSeries::default() }, ..WindParams::default() };
        assert!(matches!(WindModel::new(&p), Err(WindError::SeriesOrder { index: 1, .. })));
        let p = WindParams { base_mps: vec![0.0, f64::NAN, 0.0], ..WindParams::default() };
        assert_eq!(WindModel::new(&p).unwrap_err(), WindError::NotFinite("base_mps"));
    }
}
