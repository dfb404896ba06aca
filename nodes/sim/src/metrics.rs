//! The paper's Table 1 tracking metrics over one run, from observer samples (`observer` computes the
//! image, the plume's contour and mean line and the per-sample distances; see its docs).
//!
//! A run is the sequence of observer samples taken while the drone tracks (the caller samples only
//! in the tracking phase, at `ObserverParams::rate_hz`; `MetricsRun::is_due` keeps the rate). Over a
//! run of `N` samples:
//!
//! | metric | definition as implemented |
//! |---|---|
//! | `L_ref` | horizontal distance between the drone's first and last sampled positions, m (the paper's "total smoke tracking length"; DESIGN §3: "distance between the first and last tracking positions"). The path length is reported beside it |
//! | `μ̃_m` = `mean_dm_pct` | 100 · mean(d_m) / L_ref, the mean over the samples in which the observer sees a plume |
//! | `d̃_m,max` = `max_dm_pct` | 100 · max(d_m) / L_ref over the same samples |
//! | `μ̃_c` = `mean_dc_pct` | 100 · mean(d_c) / L_ref over the samples **outside** the plume (with a plume in view) |
//! | `d̃_c,max` = `max_dc_pct` | 100 · max(d_c) / L_ref over the same samples |
//! | `t̃_R` = `t_r_pct` | 100 · (samples inside) / N, all samples |
//!
//! Why `μ̃_c` averages over the outside samples only: the paper calls it the "normalized average
//! distance when outside the smoke plume", and its own numbers need it — steady flow with PID has
//! `t̃_R` = 95.1 %, `d̃_c,max` = 2.9 % and `μ̃_c` = 1.4 %; averaged over all samples (0 inside) the
//! mean could be at most 4.9 % · 2.9 % ≈ 0.14 %. A run that never leaves the plume reports 0 for
//! both d_c metrics (no excursion).
//!
//! A sample whose image holds no smoke at all (the plume has not formed, or has left the image)
//! counts as outside for `t̃_R` and has no d_m or d_c. A normalised metric is `None` (JSON `null`,
//! NaN in the ROS message) when `L_ref` is below `MIN_L_REF_M` or no sample supplied its distances.
//! All distances are horizontal: the observer looks straight down.

use crate::observer::{measure, AxisFrame, ObserverError, ObserverParams, PlumeShape, TopDown};
use crate::photo::{Photo, PhotoObserver, PhotoParams};
use crate::plume::Plume;
use plume_interfaces::plume_msgs::TrackingMetrics;
use plume_interfaces::std_msgs::Header;
use serde::Serialize;
use std::path::Path;

/// Shortest `L_ref` the metrics are normalised by, m: a run that did not move has no tracking length
/// and its percentages are undefined rather than infinite.
pub const MIN_L_REF_M: f64 = 1e-6;

/// Slack on the sampling schedule, s: a simulator step landing a rounding error before the due time
/// still takes the sample, so a 5 Hz observer on a 100 Hz loop samples every 20th step.
const DUE_SLACK_S: f64 = 1e-9;

/// One observer sample.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Sample {
    pub t_s: f64,
    /// The drone's position, ENU m.
    pub drone_enu_m: [f64; 3],
    /// The drone's station along the downwind axis and crosswind position, m (observer frame).
    pub station_m: f64,
    pub cross_m: f64,
    /// Whether the observer image held any smoke.
    pub plume_visible: bool,
    pub inside: bool,
    /// The mean line's crosswind position at the drone's station, m (`None` beyond the line's ends).
    pub mean_line_cross_m: Option<f64>,
    /// That mean-line point in ENU `[x, y]`, m.
    pub mean_line_enu_m: Option<[f64; 2]>,
    /// Distance to the mean line, m.
    pub d_m_m: Option<f64>,
    /// Distance to the contour, m (0 inside).
    pub d_c_m: Option<f64>,
}

/// A run's metrics (module docs for the definitions).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub scenario: String,
    pub controller: String,
    pub samples: usize,
    pub samples_inside: usize,
    /// Samples outside the plume with a plume in view (those `mean_dc` averages over).
    pub samples_outside: usize,
    /// Samples whose observer image held no smoke.
    pub samples_without_plume: usize,
    /// Time from the first to the last sample, s.
    pub duration_s: f64,
    pub l_ref_m: f64,
    /// Horizontal length of the sampled path, m.
    pub path_length_m: f64,
    pub mean_dm_m: Option<f64>,
    pub max_dm_m: Option<f64>,
    pub mean_dc_m: Option<f64>,
    pub max_dc_m: Option<f64>,
    pub mean_dm_pct: Option<f64>,
    pub max_dm_pct: Option<f64>,
    pub mean_dc_pct: Option<f64>,
    pub max_dc_pct: Option<f64>,
    pub t_r_pct: Option<f64>,
}

impl Summary {
    /// The ROS message for this summary, with the current sample's distances (`current`: normally
    /// the run's last sample). Undefined values are NaN.
    pub fn to_msg(&self, header: Header, current: Option<&Sample>) -> TrackingMetrics {
        let f = |v: Option<f64>| v.map_or(f32::NAN, |v| v as f32);
        TrackingMetrics {
            header,
            scenario: self.scenario.clone(),
            controller: self.controller.clone(),
            samples: u32::try_from(self.samples).unwrap_or(u32::MAX),
            l_ref_m: self.l_ref_m as f32,
            mean_dm_pct: f(self.mean_dm_pct),
            max_dm_pct: f(self.max_dm_pct),
            mean_dc_pct: f(self.mean_dc_pct),
            max_dc_pct: f(self.max_dc_pct),
            t_r_pct: f(self.t_r_pct),
            d_m_m: f(current.and_then(|s| s.d_m_m)),
            d_c_m: f(current.and_then(|s| s.d_c_m)),
            inside: current.is_some_and(|s| s.inside),
        }
    }
}

impl PhotoRun {
    fn sample(&mut self, t_s: f64, drone_enu_m: [f64; 3], plume: &Plume, frame: AxisFrame) {
        if self.observer.is_none() {
            match PhotoObserver::new(&self.run.params.photo, frame) {
                Ok(o) => self.observer = Some(o),
                // validated with the observer's parameters; nothing to photograph with otherwise
                Err(_) => return,
            }
        }
        let Some(obs) = self.observer.as_mut() else { return };
        let photo = obs.photograph(plume);
        let shape = photo.shape(self.run.params.mean_line_smoothing_m);
        // a drone outside the photo is seen nowhere: its ground point, which is off the photo's grid
        let sc = obs.project_drone(drone_enu_m).unwrap_or_else(|| frame.to_frame(drone_enu_m));
        self.run.sample_at(t_s, drone_enu_m, sc, shape.as_ref(), frame);
        self.thresholds.push(photo.threshold);
        self.last = Some(photo);
    }

    /// Mean of the photos' Otsu thresholds (grey levels), if any photo was taken.
    pub fn mean_threshold(&self) -> Option<f64> {
        (!self.thresholds.is_empty()).then(|| self.thresholds.iter().map(|&t| f64::from(t)).sum::<f64>() / self.thresholds.len() as f64)
    }
}

/// How the photo observer decides what is smoke, as `report.json` names it.
pub const PHOTO_METHOD: &str = "photo: the authors' method — a nadir photo from the observer drone (photo.rs), grey > Otsu's threshold, largest external contour filled, per-row mean line, the drone projected through the same camera";

/// How the observer decides what is smoke, as `report.json` names it.
pub const COLUMN_METHOD: &str = "column density: cells of the top-down column density at or above the threshold, largest 8-connected region with holes filled";

/// What a [`Summary`] is computed from, updated per sample: a run of any length costs the same
/// memory (the soak's 30 minutes grew the simulator 5.6 MiB when every observer kept its samples).
#[derive(Debug, Clone, Default)]
struct Totals {
    samples: usize,
    inside: usize,
    visible: usize,
    /// (time, drone position) of the first and the last sample.
    first: Option<(f64, [f64; 3])>,
    last: Option<(f64, [f64; 3])>,
    path_length_m: f64,
    /// Sum, count and maximum of d_m over the samples that have it, and of d_c over the samples
    /// outside with a plume in view.
    dm: (f64, usize, Option<f64>),
    dc: (f64, usize, Option<f64>),
}

impl Totals {
    fn add(&mut self, s: &Sample) {
        let horizontal = |a: [f64; 3], b: [f64; 3]| (b[0] - a[0]).hypot(b[1] - a[1]);
        if let Some((_, p)) = self.last {
            self.path_length_m += horizontal(p, s.drone_enu_m);
        }
        self.first.get_or_insert((s.t_s, s.drone_enu_m));
        self.last = Some((s.t_s, s.drone_enu_m));
        self.samples += 1;
        self.inside += usize::from(s.inside);
        self.visible += usize::from(s.plume_visible);
        let acc = |a: &mut (f64, usize, Option<f64>), v: f64| {
            a.0 += v;
            a.1 += 1;
            a.2 = Some(a.2.map_or(v, |m| m.max(v)));
        };
        if let Some(d) = s.d_m_m {
            acc(&mut self.dm, d);
        }
        if let (true, false, Some(d)) = (s.plume_visible, s.inside, s.d_c_m) {
            acc(&mut self.dc, d);
        }
    }
}

/// Accumulates observer samples over one tracking run: the observer of `params` and, sampled at
/// the same instants on the same observer image, one more per `params.compare_thresholds_kgpm2`.
/// Only this observer keeps its samples (the time series of `write_csv`, 5 Hz × ~130 B, about
/// 2.3 MB an hour); the comparison and photo observers keep their totals.
#[derive(Debug, Clone)]
pub struct MetricsRun {
    scenario: String,
    controller: String,
    params: ObserverParams,
    totals: Totals,
    /// Every sample (`None`: totals and the newest sample only).
    samples: Option<Vec<Sample>>,
    newest: Option<Sample>,
    next_due_s: Option<f64>,
    compare: Vec<MetricsRun>,
    /// The photo observer (made at the first sample, when the plume's frame is known) and its run.
    photo: Option<Box<PhotoRun>>,
}

/// The photo observer's camera, its samples and the Otsu thresholds its photos got.
#[derive(Debug, Clone)]
pub struct PhotoRun {
    observer: Option<PhotoObserver>,
    pub run: MetricsRun,
    pub thresholds: Vec<u8>,
    /// The last photo (the run's figure draws it).
    pub last: Option<Photo>,
}

impl MetricsRun {
    /// A run with the default observer and no comparison observers.
    pub fn new(scenario: &str, controller: &str) -> MetricsRun {
        let params = ObserverParams {
            compare_thresholds_kgpm2: Vec::new(),
            photo: PhotoParams { enabled: false, ..PhotoParams::default() },
            ..ObserverParams::default()
        };
        MetricsRun {
            scenario: scenario.to_string(),
            controller: controller.to_string(),
            params,
            totals: Totals::default(),
            samples: Some(Vec::new()),
            newest: None,
            next_due_s: None,
            compare: Vec::new(),
            photo: None,
        }
    }

    pub fn with_params(scenario: &str, controller: &str, params: ObserverParams) -> Result<MetricsRun, ObserverError> {
        params.validate()?;
        let compare = params
            .compare_thresholds_kgpm2
            .iter()
            .map(|&t| MetricsRun {
                params: ObserverParams {
                    threshold_kgpm2: t,
                    compare_thresholds_kgpm2: Vec::new(),
                    photo: PhotoParams { enabled: false, ..params.photo.clone() },
                    ..params.clone()
                },
                samples: None,
                ..MetricsRun::new(scenario, controller)
            })
            .collect();
        let photo = params.photo.enabled.then(|| {
            let run = MetricsRun {
                params: ObserverParams {
                    rate_hz: params.photo.rate_hz,
                    compare_thresholds_kgpm2: Vec::new(),
                    photo: PhotoParams { enabled: false, ..params.photo.clone() },
                    ..params.clone()
                },
                samples: None,
                ..MetricsRun::new(scenario, controller)
            };
            Box::new(PhotoRun { observer: None, run, thresholds: Vec::new(), last: None })
        });
        Ok(MetricsRun { params, compare, photo, ..MetricsRun::new(scenario, controller) })
    }

    /// The photo observer's run, when `observer.photo.enabled`.
    pub fn photo(&self) -> Option<&PhotoRun> {
        self.photo.as_deref()
    }

    /// The comparison observers' runs, in `compare_thresholds_kgpm2` order.
    pub fn comparison(&self) -> &[MetricsRun] {
        &self.compare
    }

    pub fn params(&self) -> &ObserverParams {
        &self.params
    }
    pub fn scenario(&self) -> &str {
        &self.scenario
    }
    pub fn controller(&self) -> &str {
        &self.controller
    }
    /// Every sample of this observer (empty for the comparison and photo observers, which keep
    /// totals only).
    pub fn samples(&self) -> &[Sample] {
        self.samples.as_deref().unwrap_or_default()
    }

    /// Whether a sample is due at `t_s` at `rate_hz` (always for the first one).
    pub fn is_due(&self, t_s: f64) -> bool {
        self.next_due_s.is_none_or(|due| t_s >= due - DUE_SLACK_S)
    }

    /// Take a sample: the observer image of `plume` in the frame of its source and `mean_wind_mps`,
    /// and the drone at `drone_enu_m` measured against it.
    pub fn sample(&mut self, t_s: f64, drone_enu_m: [f64; 3], plume: &Plume, mean_wind_mps: [f64; 3]) -> Sample {
        let image = TopDown::from_plume(plume, mean_wind_mps, &self.params);
        if let Some(ph) = self.photo.as_deref_mut() {
            if ph.run.is_due(t_s) {
                ph.sample(t_s, drone_enu_m, plume, image.geom.frame);
            }
        }
        self.sample_image(t_s, drone_enu_m, &image)
    }

    /// Take a sample on an already computed observer image (this observer and the comparison ones).
    pub fn sample_image(&mut self, t_s: f64, drone_enu_m: [f64; 3], image: &TopDown) -> Sample {
        for c in &mut self.compare {
            let shape = PlumeShape::from_image(image, &c.params);
            c.sample_shape(t_s, drone_enu_m, shape.as_ref(), image.geom.frame);
        }
        let shape = PlumeShape::from_image(image, &self.params);
        self.sample_shape(t_s, drone_enu_m, shape.as_ref(), image.geom.frame)
    }

    /// Take a sample against an already computed plume shape (`None`: no smoke in view) in `frame`.
    pub fn sample_shape(&mut self, t_s: f64, drone_enu_m: [f64; 3], shape: Option<&PlumeShape>, frame: AxisFrame) -> Sample {
        let frame = shape.map_or(frame, |s| s.geom.frame);
        let sc = frame.to_frame(drone_enu_m);
        self.sample_at(t_s, drone_enu_m, sc, shape, frame)
    }

    /// Take a sample of the drone at `drone_enu_m`, seen at the frame point `sc` (the photo
    /// observer sees it displaced by parallax).
    fn sample_at(&mut self, t_s: f64, drone_enu_m: [f64; 3], sc: [f64; 2], shape: Option<&PlumeShape>, frame: AxisFrame) -> Sample {
        let m = measure(shape, sc);
        let sample = Sample {
            t_s,
            drone_enu_m,
            station_m: sc[0],
            cross_m: sc[1],
            plume_visible: shape.is_some(),
            inside: m.inside,
            mean_line_cross_m: m.mean_line_cross_m,
            mean_line_enu_m: m.mean_line_cross_m.map(|c| frame.to_enu([sc[0], c])),
            d_m_m: m.d_m_m,
            d_c_m: m.d_c_m,
        };
        let period = 1.0 / self.params.rate_hz;
        let mut next = self.next_due_s.unwrap_or(t_s) + period;
        if next <= t_s {
            next = t_s + period; // after a gap, restart the schedule instead of bursting
        }
        self.next_due_s = Some(next);
        self.totals.add(&sample);
        if let Some(all) = self.samples.as_mut() {
            all.push(sample.clone());
        }
        self.newest = Some(sample.clone());
        sample
    }

    /// The run's metrics so far.
    pub fn summary(&self) -> Summary {
        let t = &self.totals;
        let l_ref_m = match (t.first, t.last) {
            (Some((_, a)), Some((_, b))) => (b[0] - a[0]).hypot(b[1] - a[1]),
            _ => 0.0,
        };
        let mean = |a: (f64, usize, Option<f64>)| (a.1 > 0).then(|| a.0 / a.1 as f64);
        // never outside with a plume in view: no excursion, both d_c metrics 0
        let (mean_dc_m, max_dc_m) = if t.dc.1 == 0 && t.visible > 0 { (Some(0.0), Some(0.0)) } else { (mean(t.dc), t.dc.2) };
        let pct = |v: Option<f64>| if l_ref_m >= MIN_L_REF_M { v.map(|v| 100.0 * v / l_ref_m) } else { None };
        let (mean_dm_m, max_dm_m) = (mean(t.dm), t.dm.2);
        Summary {
            scenario: self.scenario.clone(),
            controller: self.controller.clone(),
            samples: t.samples,
            samples_inside: t.inside,
            samples_outside: t.visible - t.inside,
            samples_without_plume: t.samples - t.visible,
            duration_s: match (t.first, t.last) {
                (Some((a, _)), Some((b, _))) => b - a,
                _ => 0.0,
            },
            l_ref_m,
            path_length_m: t.path_length_m,
            mean_dm_m,
            max_dm_m,
            mean_dc_m,
            max_dc_m,
            mean_dm_pct: pct(mean_dm_m),
            max_dm_pct: pct(max_dm_m),
            mean_dc_pct: pct(mean_dc_m),
            max_dc_pct: pct(max_dc_m),
            t_r_pct: (t.samples > 0).then(|| 100.0 * t.inside as f64 / t.samples as f64),
        }
    }

    /// `plume_msgs/TrackingMetrics` for the run so far, with the last sample as the current one.
    pub fn to_msg(&self, header: Header) -> TrackingMetrics {
        self.summary().to_msg(header, self.newest.as_ref())
    }

    /// The run report: scenario, controller, the observer's parameters, the summary (metrics,
    /// L_ref, sample counts) and the paper's Table 1 row for this scenario and controller (or null).
    /// The time series is in `write_csv`.
    pub fn report_json(&self) -> serde_json::Value {
        let summary = self.summary();
        let metrics = |s: &Summary| {
            serde_json::json!({
                "mean_dm_pct": s.mean_dm_pct,
                "max_dm_pct": s.max_dm_pct,
                "mean_dc_pct": s.mean_dc_pct,
                "max_dc_pct": s.max_dc_pct,
                "t_r_pct": s.t_r_pct,
            })
        };
        let mut comparison: Vec<serde_json::Value> = self
            .compare
            .iter()
            .map(|c| {
                serde_json::json!({
                    "method": "column",
                    "threshold_kgpm2": c.params.threshold_kgpm2,
                    "optical_depth": c.params.optical_depth(),
                    "metrics": metrics(&c.summary()),
                })
            })
            .collect();
        if let Some(ph) = self.photo() {
            comparison.push(serde_json::json!({
                "method": "photo",
                "description": PHOTO_METHOD,
                "otsu_threshold_grey_mean": ph.mean_threshold(),
                "rate_hz": ph.run.params.rate_hz,
                "samples": ph.run.totals.samples,
                "metrics": metrics(&ph.run.summary()),
            }));
        }
        serde_json::json!({
            "scenario": self.scenario,
            "controller": self.controller,
            "metrics": metrics(&summary),
            "l_ref_m": summary.l_ref_m,
            "samples": summary.samples,
            "summary": summary,
            "observer_method": {
                "method": "column",
                "description": COLUMN_METHOD,
                "threshold_kgpm2": self.params.threshold_kgpm2,
                "optical_depth": self.params.optical_depth(),
            },
            "observer_comparison": comparison,
            "observer": self.params,
            "paper": paper_row(&self.scenario, &self.controller),
            "definitions": {
                "l_ref_m": "horizontal distance between the first and last sampled drone positions",
                "mean_dm_pct": "mean distance to the mean line over samples with a plume in view, % of L_ref",
                "mean_dc_pct": "mean distance to the contour over samples outside the plume, % of L_ref",
                "t_r_pct": "samples inside the plume, % of all samples",
            },
        })
    }

    /// Write `report_json` to `path`, pretty-printed.
    pub fn write_report(&self, path: &Path) -> Result<(), ObserverError> {
        let text = serde_json::to_string_pretty(&self.report_json()).unwrap_or_default();
        std::fs::write(path, text + "\n").map_err(|source| ObserverError::Io { path: path.display().to_string(), source })
    }

    /// The time series as CSV: one row per sample, empty fields for undefined values, `inside` and
    /// `plume_visible` as 1/0.
    pub fn csv_string(&self) -> String {
        let mut out = String::from(CSV_HEADER);
        out.push('\n');
        let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.3}"));
        for s in self.samples() {
            let p = s.drone_enu_m;
            out.push_str(&format!(
                "{:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{},{},{},{},{},{},{}\n",
                s.t_s,
                p[0],
                p[1],
                p[2],
                s.station_m,
                s.cross_m,
                u8::from(s.plume_visible),
                u8::from(s.inside),
                opt(s.mean_line_cross_m),
                opt(s.mean_line_enu_m.map(|q| q[0])),
                opt(s.mean_line_enu_m.map(|q| q[1])),
                opt(s.d_m_m),
                opt(s.d_c_m),
            ));
        }
        out
    }

    /// Write `csv_string` to `path`.
    pub fn write_csv(&self, path: &Path) -> Result<(), ObserverError> {
        std::fs::write(path, self.csv_string()).map_err(|source| ObserverError::Io { path: path.display().to_string(), source })
    }
}

/// Columns of `MetricsRun::csv_string`: time, drone ENU position, its observer-frame station and
/// crosswind position, whether smoke was in view and the drone inside, the mean line at the drone's
/// station (crosswind and ENU x, y: for wind along +y, `mean_line_x_m` is the plume's centre-line x),
/// and the two distances.
pub const CSV_HEADER: &str = "t_s,x_m,y_m,z_m,station_m,cross_m,plume_visible,inside,mean_line_cross_m,mean_line_x_m,mean_line_y_m,d_m_m,d_c_m";

/// One row of the paper's Table 1 (simulation): mean and standard deviation over 5 runs, percent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PaperRow {
    pub scenario: &'static str,
    pub controller: &'static str,
    pub mean_dm_pct: [f64; 2],
    pub max_dm_pct: [f64; 2],
    pub mean_dc_pct: [f64; 2],
    pub max_dc_pct: [f64; 2],
    pub t_r_pct: [f64; 2],
}

const fn row(scenario: &'static str, controller: &'static str, v: [[f64; 2]; 5]) -> PaperRow {
    PaperRow { scenario, controller, mean_dm_pct: v[0], max_dm_pct: v[1], mean_dc_pct: v[2], max_dc_pct: v[3], t_r_pct: v[4] }
}

/// The paper's Table 1 (DESIGN §3), `[mean, std]` per metric.
pub const PAPER_TABLE1: [PaperRow; 8] = [
    row("S", "PID", [[1.6, 0.2], [7.5, 2.1], [1.4, 0.6], [2.9, 0.7], [95.1, 2.5]]),
    row("S", "DRL", [[1.4, 0.2], [7.0, 2.3], [1.8, 1.2], [4.0, 3.3], [94.1, 1.4]]),
    row("UL", "PID", [[4.0, 0.4], [11.9, 2.2], [2.5, 1.3], [6.6, 3.1], [87.1, 2.2]]),
    row("UL", "DRL", [[1.8, 0.5], [10.1, 2.3], [2.5, 1.1], [8.4, 3.3], [86.9, 1.8]]),
    row("UH", "PID", [[7.2, 1.5], [28.1, 10.9], [5.3, 3.8], [18.6, 7.4], [69.4, 4.7]]),
    row("UH", "DRL", [[5.4, 1.1], [26.0, 8.4], [4.6, 3.1], [12.3, 6.5], [85.0, 6.4]]),
    row("U3D", "PID", [[4.1, 0.6], [15.5, 6.5], [4.5, 2.6], [12.8, 5.9], [79.5, 2.3]]),
    row("U3D", "DRL", [[1.9, 0.5], [10.6, 4.4], [1.5, 2.1], [4.3, 4.3], [95.0, 4.1]]),
];

/// The paper's row for a scenario (`S`, `UL`, `UH`, `U3D`) and controller (`PID`, `DRL`), any case.
pub fn paper_row(scenario: &str, controller: &str) -> Option<PaperRow> {
    PAPER_TABLE1.iter().copied().find(|r| r.scenario.eq_ignore_ascii_case(scenario.trim()) && r.controller.eq_ignore_ascii_case(controller.trim()))
}

/// Mean and sample standard deviation (n − 1; 0 for one value) of the defined values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanStd {
    pub mean: f64,
    pub std: f64,
    pub n: usize,
}

impl MeanStd {
    pub fn of(values: impl IntoIterator<Item = Option<f64>>) -> Option<MeanStd> {
        let v: Vec<f64> = values.into_iter().flatten().collect();
        if v.is_empty() {
            return None;
        }
        let n = v.len();
        let mean = v.iter().sum::<f64>() / n as f64;
        let var = if n > 1 { v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64 } else { 0.0 };
        Some(MeanStd { mean, std: var.sqrt(), n })
    }
}

/// Table 1's cell for several runs of one (scenario, controller): mean ± std per metric.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Aggregate {
    pub runs: usize,
    pub mean_dm_pct: Option<MeanStd>,
    pub max_dm_pct: Option<MeanStd>,
    pub mean_dc_pct: Option<MeanStd>,
    pub max_dc_pct: Option<MeanStd>,
    pub t_r_pct: Option<MeanStd>,
}

/// Mean ± std of each metric over `runs` (the paper: 5 runs per scenario and controller).
pub fn aggregate(runs: &[Summary]) -> Aggregate {
    Aggregate {
        runs: runs.len(),
        mean_dm_pct: MeanStd::of(runs.iter().map(|r| r.mean_dm_pct)),
        max_dm_pct: MeanStd::of(runs.iter().map(|r| r.max_dm_pct)),
        mean_dc_pct: MeanStd::of(runs.iter().map(|r| r.mean_dc_pct)),
        max_dc_pct: MeanStd::of(runs.iter().map(|r| r.max_dc_pct)),
        t_r_pct: MeanStd::of(runs.iter().map(|r| r.t_r_pct)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observer::{GridGeom, Mask};
    use crate::plume::PlumeParams;
    use plume_interfaces::builtin_interfaces::Time;

    const CELL: f64 = 0.5;

    fn frame() -> AxisFrame {
        AxisFrame::from_wind([0.0, 0.0, 2.0], [0.0, 4.5, 0.0])
    }

    /// The plume |x| <= 5 along +y (frame: s = y, c = x).
    fn band() -> PlumeShape {
        let g = GridGeom::new(frame(), &ObserverParams::default());
        PlumeShape::from_mask(&Mask::from_fn(g, |_, c| c.abs() <= 5.0), 4.0).expect("smoke")
    }

    fn close(a: Option<f64>, b: f64, tol: f64) -> bool {
        a.is_some_and(|a| (a - b).abs() <= tol)
    }

    #[test]
    fn l_ref_is_the_horizontal_first_to_last_distance() {
        let shape = band();
        let mut run = MetricsRun::new("S", "PID");
        for (k, p) in [[0.0, 60.0, 3.0], [1.0, 40.0, 3.0], [3.0, 20.0, 8.0]].into_iter().enumerate() {
            run.sample_shape(k as f64, p, Some(&shape), frame());
        }
        let s = run.summary();
        assert!((s.l_ref_m - 3.0_f64.hypot(40.0)).abs() < 1e-12, "{}", s.l_ref_m);
        assert!((s.path_length_m - (1.0_f64.hypot(20.0) + 2.0_f64.hypot(20.0))).abs() < 1e-12);
        assert_eq!((s.samples, s.duration_s), (3, 2.0));
    }

    #[test]
    fn scripted_run_gives_known_metrics() {
        // 10 samples flying up the band from y = 80 to y = 26; 3 excursions to x = 8, 10, 15
        let shape = band();
        let mut run = MetricsRun::new("S", "PID");
        for k in 0..10 {
            let x = match k {
                2 => 8.0,
                4 => 10.0,
                6 => 15.0,
                _ => 0.0,
            };
            run.sample_shape(0.2 * k as f64, [x, 80.0 - 6.0 * k as f64, 3.0], Some(&shape), frame());
        }
        let s = run.summary();
        assert_eq!((s.samples, s.samples_inside, s.samples_outside, s.samples_without_plume), (10, 7, 3, 0));
        assert_eq!(s.t_r_pct, Some(70.0));
        assert_eq!(s.l_ref_m, 54.0);
        // d_m: 0 inside (within a cell), 8, 10, 15 outside
        assert!(close(s.mean_dm_m, 3.3, CELL) && close(s.max_dm_m, 15.0, CELL), "{:?} {:?}", s.mean_dm_m, s.max_dm_m);
        // d_c over the outside samples only: 3, 5, 10 from the edge at 5
        assert!(close(s.mean_dc_m, 6.0, CELL) && close(s.max_dc_m, 10.0, CELL), "{:?} {:?}", s.mean_dc_m, s.max_dc_m);
        assert!(close(s.mean_dm_pct, 100.0 * 3.3 / 54.0, 100.0 * CELL / 54.0));
        assert!(close(s.max_dc_pct, 100.0 * 10.0 / 54.0, 100.0 * CELL / 54.0));
        assert_eq!(s.mean_dc_pct.unwrap(), 100.0 * s.mean_dc_m.unwrap() / 54.0);
        let x = &run.samples()[2];
        assert!(!x.inside && close(x.mean_line_cross_m, 0.0, CELL) && close(x.mean_line_enu_m.map(|q| q[0]), 0.0, CELL));
        assert_eq!(x.mean_line_enu_m.map(|q| q[1]), Some(68.0));
    }

    #[test]
    fn never_outside_and_never_seen() {
        let shape = band();
        let mut run = MetricsRun::new("S", "DRL");
        for k in 0..5 {
            run.sample_shape(k as f64, [0.0, 50.0 - k as f64, 3.0], Some(&shape), frame());
        }
        let s = run.summary();
        assert_eq!((s.t_r_pct, s.mean_dc_pct, s.max_dc_pct), (Some(100.0), Some(0.0), Some(0.0)));
        // two samples with no smoke in view: outside for t_R, no distances
        run.sample_shape(5.0, [0.0, 45.0, 3.0], None, frame());
        run.sample_shape(6.0, [0.0, 44.0, 3.0], None, frame());
        let s = run.summary();
        assert_eq!((s.samples, s.samples_without_plume, s.samples_outside), (7, 2, 0));
        assert!((s.t_r_pct.unwrap() - 500.0 / 7.0).abs() < 1e-9);
        assert_eq!(s.l_ref_m, 6.0);
        let last = run.samples().last().unwrap();
        assert!(!last.plume_visible && last.d_m_m.is_none() && last.d_c_m.is_none());
        // a run that did not move has no normalised metrics; an empty run has none at all
        let mut still = MetricsRun::new("S", "PID");
        still.sample_shape(0.0, [0.0, 50.0, 3.0], Some(&shape), frame());
        let s = still.summary();
        assert_eq!((s.mean_dm_pct, s.t_r_pct), (None, Some(100.0)));
        let s = MetricsRun::new("S", "PID").summary();
        assert_eq!((s.samples, s.t_r_pct, s.mean_dm_m), (0, None, None));
    }

    #[test]
    fn message_report_and_csv() {
        let shape = band();
        let mut run = MetricsRun::new("UH", "pid");
        run.sample_shape(0.0, [0.0, 80.0, 3.0], Some(&shape), frame());
        run.sample_shape(0.2, [12.0, 60.0, 3.0], Some(&shape), frame());
        run.sample_shape(0.4, [0.0, 40.0, 3.0], None, frame());
        let header = Header::new(Time { sec: 12, nanosec: 5 }, "map");
        let msg = run.to_msg(header.clone());
        assert_eq!((msg.header, msg.scenario.as_str(), msg.controller.as_str(), msg.samples), (header, "UH", "pid", 3));
        assert_eq!(msg.l_ref_m, 40.0);
        assert!((msg.t_r_pct - 100.0 / 3.0).abs() < 1e-4);
        // 7.25 m across to the edge cells' centres, the nearest a quarter-cell along (y = 60 is a row edge)
        assert!((msg.max_dc_pct - 100.0 * 7.25f64.hypot(0.25) as f32 / 40.0).abs() < 1e-4, "{}", msg.max_dc_pct);
        assert!(msg.d_m_m.is_nan() && msg.d_c_m.is_nan() && !msg.inside, "the last sample saw no plume");
        let mid = run.summary().to_msg(Header::default(), run.samples().get(1));
        assert!((mid.d_c_m - 7.25f64.hypot(0.25) as f32).abs() < 1e-5 && !mid.inside);

        let report = run.report_json();
        assert_eq!(report["scenario"], "UH");
        assert_eq!(report["samples"], 3);
        assert_eq!(report["l_ref_m"], 40.0);
        assert_eq!(report["paper"]["t_r_pct"][0], 69.4);
        assert_eq!(report["summary"]["samples_without_plume"], 1);
        assert!(report["metrics"]["t_r_pct"].as_f64().is_some());
        assert!(MetricsRun::new("gusty", "PID").report_json()["paper"].is_null());

        let csv = run.csv_string();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 4);
        assert_eq!(lines[0], CSV_HEADER);
        assert_eq!(lines[1], "0.000,0.000,80.000,3.000,80.000,0.000,1,1,0.000,0.000,80.000,0.000,0.000");
        assert_eq!(lines[3], "0.400,0.000,40.000,3.000,40.000,0.000,0,0,,,,,");
        assert!(lines.iter().all(|l| l.split(',').count() == 13));
        let dir = std::env::temp_dir();
        let (csv_path, json_path) =
            (dir.join(format!("plume_metrics_{}.csv", std::process::id())), dir.join(format!("plume_metrics_{}.json", std::process::id())));
        run.write_csv(&csv_path).unwrap();
        run.write_report(&json_path).unwrap();
        assert_eq!(std::fs::read_to_string(&csv_path).unwrap(), csv);
        let back: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json_path).unwrap()).unwrap();
        assert_eq!(back, report);
        let _ = (std::fs::remove_file(&csv_path), std::fs::remove_file(&json_path));
        assert!(matches!(run.write_csv(Path::new("/nonexistent-dir/m.csv")), Err(ObserverError::Io { .. })));
    }

    #[test]
    fn paper_table_and_aggregate() {
        let r = paper_row("u3d", " DRL").unwrap();
        assert_eq!((r.mean_dm_pct, r.t_r_pct), ([1.9, 0.5], [95.0, 4.1]));
        assert_eq!(paper_row("S", "auto"), None);
        let mk = |t: Option<f64>| Summary { t_r_pct: t, ..MetricsRun::new("S", "PID").summary() };
        let a = aggregate(&[mk(Some(90.0)), mk(Some(94.0)), mk(None), mk(Some(92.0))]);
        let t = a.t_r_pct.unwrap();
        assert_eq!((a.runs, t.n, t.mean, t.std), (4, 3, 92.0, 2.0));
        assert_eq!(a.mean_dm_pct, None);
    }

    #[test]
    fn sampling_keeps_the_rate() {
        let shape = band();
        let mut run = MetricsRun::with_params("S", "PID", ObserverParams { rate_hz: 5.0, ..ObserverParams::default() }).unwrap();
        for step in 0..1000 {
            let t = step as f64 * 0.01;
            if run.is_due(t) {
                run.sample_shape(t, [0.0, 50.0, 3.0], Some(&shape), frame());
            }
        }
        assert_eq!(run.samples().len(), 50);
        assert!(run.samples().windows(2).all(|w| ((w[1].t_s - w[0].t_s) - 0.2).abs() < 1e-6));
        assert!(MetricsRun::with_params("S", "PID", ObserverParams { rate_hz: 0.0, ..ObserverParams::default() }).is_err());
    }

    #[test]
    fn an_observer_without_its_samples_has_the_same_totals() {
        let shape = band();
        let mut run = MetricsRun::new("S", "PID");
        let mut totals_only = MetricsRun { samples: None, ..MetricsRun::new("S", "PID") };
        for k in 0..40 {
            // up the band, every fourth sample 8 m to the side (outside, 3 m from the edge)
            let x = if k % 4 == 3 { 8.0 } else { 0.0 };
            for r in [&mut run, &mut totals_only] {
                r.sample_shape(k as f64 * 0.2, [x, 80.0 - k as f64, 3.0], Some(&shape), frame());
            }
        }
        assert_eq!((run.samples().len(), totals_only.samples().len()), (40, 0));
        let s = run.summary();
        assert_eq!(totals_only.summary(), s);
        assert_eq!(totals_only.to_msg(Header::default()), run.to_msg(Header::default()));
        assert_eq!((s.samples, s.samples_inside, s.samples_outside), (40, 30, 10));
        assert!(close(s.mean_dc_m, 3.0, 0.5) && close(s.max_dc_m, 3.0, 0.5), "{:?} {:?}", s.mean_dc_m, s.max_dc_m);
        assert!((s.duration_s - 7.8).abs() < 1e-9 && (s.l_ref_m - 8f64.hypot(39.0)).abs() < 1e-9);
    }

    fn fly(meander: bool, x_m: f64) -> MetricsRun {
        let mut p = PlumeParams::default();
        if !meander {
            p.meander.sigma_mps = vec![0.0; 3];
        }
        let mut plume = Plume::new(&p, 21).unwrap();
        let wind = [0.0, 4.5, 0.0];
        for _ in 0..500 {
            plume.step(0.1, wind);
        }
        // the drone flies up the axis from y = 80 to y = 20 at 1 m/s, sampled at 5 Hz
        let mut run = MetricsRun::new("S", "scripted");
        for step in 0..=600 {
            let t = step as f64 * 0.1;
            plume.step(0.1, wind);
            if run.is_due(t) {
                run.sample(t, [x_m, 80.0 - t, 3.0], &plume, wind);
            }
        }
        run
    }

    #[test]
    fn end_to_end_steady_plume() {
        let on = fly(false, 0.0);
        let s = on.summary();
        assert_eq!(s.samples, 301);
        assert!((s.l_ref_m - 60.0).abs() < 1e-9);
        assert_eq!(s.t_r_pct, Some(100.0));
        assert!(s.mean_dm_m.unwrap() < 1.0 && s.max_dm_m.unwrap() < 2.0, "{:?} {:?}", s.mean_dm_m, s.max_dm_m);
        assert_eq!(s.max_dc_pct, Some(0.0));
        let worst = on.samples().iter().map(|x| x.mean_line_enu_m.map_or(f64::INFINITY, |q| q[0].abs())).fold(0.0, f64::max);
        // no meander, but each puff's own relative dispersion jitters the instantaneous line by ~1 m
        assert!(worst < 2.5, "mean line x strays {worst} m");
        // 25 m to the side the drone is never inside and stays 15-22 m from the outline
        let off = fly(false, 25.0).summary();
        assert_eq!(off.t_r_pct, Some(0.0));
        assert!(off.mean_dc_m.is_some_and(|d| d > 15.0 && d < 22.0), "{:?}", off.mean_dc_m);
        assert!(off.mean_dm_m.is_some_and(|d| (d - 25.0).abs() < 1.5), "{:?}", off.mean_dm_m);
        // deterministic: the same seed gives the same series
        assert_eq!(fly(true, 0.0).csv_string(), fly(true, 0.0).csv_string());
    }
}
