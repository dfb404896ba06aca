//! The observer's parameters and errors.

use super::*;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObserverParams {
    /// Cell (pixel) size of the observer image, m. 0.5 m resolves the 3–4 m-wide plume at the source
    /// and keeps the image at 320 × 200 cells for the default extent.
    pub cell_m: f64,
    /// Nearest station of the image, m along the downwind axis from the source (negative: upwind),
    /// so a drone that overshoots the source stays in view.
    pub downwind_min_m: f64,
    /// Farthest station, m. The paper's runs start tens of metres downwind; 150 m holds the whole
    /// run with margin.
    pub downwind_max_m: f64,
    /// Half-width of the image across the axis, m. ±50 m holds the meandering plume (its centre
    /// strays up to ≈ 15 m in UH) and a drone that loses it.
    pub crosswind_half_m: f64,
    /// Column density that counts as smoke, kg/m² (module docs: "Default threshold").
    pub threshold_kgpm2: f64,
    /// Observer samples per second. 5 Hz gives hundreds of samples in a run of a minute, far
    /// faster than the plume changes (meander time scale 10 s).
    pub rate_hz: f64,
    /// Half-power wavelength of the mean-line smoother, m (0: no smoothing).
    pub mean_line_smoothing_m: f64,
    /// Further thresholds each run is scored at beside `threshold_kgpm2`, kg/m² (report.json's
    /// `observer_comparison`); empty: none.
    pub compare_thresholds_kgpm2: Vec<f64>,
    /// The authors' method, scored beside the column observers (`photo`).
    pub photo: crate::photo::PhotoParams,
}

impl ObserverParams {
    /// The observer's threshold as an optical depth.
    pub fn optical_depth(&self) -> f64 {
        self.threshold_kgpm2 * SMOKE_MASS_EXTINCTION_M2PKG
    }
}

impl Default for ObserverParams {
    fn default() -> Self {
        ObserverParams {
            cell_m: 0.5,
            downwind_min_m: -10.0,
            downwind_max_m: 150.0,
            crosswind_half_m: 50.0,
            threshold_kgpm2: DEFAULT_THRESHOLD_KGPM2,
            rate_hz: 5.0,
            mean_line_smoothing_m: 4.0,
            compare_thresholds_kgpm2: COMPARE_THRESHOLDS_KGPM2.to_vec(),
            photo: crate::photo::PhotoParams::default(),
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ObserverError {
    #[error("observer.{name} must be {expect}, got {value}")]
    Invalid { name: &'static str, expect: &'static str, value: f64 },
    #[error("{0}")]
    Photo(String),
    #[error(transparent)]
    Render(#[from] crate::render::RenderError),
    #[error("{path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: PNG encoding failed: {source}")]
    Png {
        path: String,
        #[source]
        source: png::EncodingError,
    },
}

pub(super) fn check(name: &'static str, expect: &'static str, ok: bool, value: f64) -> Result<(), ObserverError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(ObserverError::Invalid { name, expect, value })
    }
}

impl ObserverParams {
    pub fn validate(&self) -> Result<(), ObserverError> {
        check("cell_m", "in (0, 10]", self.cell_m > 0.0 && self.cell_m <= 10.0, self.cell_m)?;
        check("downwind_min_m", "finite", true, self.downwind_min_m)?;
        check("downwind_max_m", "greater than downwind_min_m", self.downwind_max_m > self.downwind_min_m, self.downwind_max_m)?;
        check("crosswind_half_m", "> 0", self.crosswind_half_m > 0.0, self.crosswind_half_m)?;
        let cells = ((self.downwind_max_m - self.downwind_min_m) / self.cell_m).ceil() * (2.0 * self.crosswind_half_m / self.cell_m).ceil();
        check("cell_m", "large enough for at most 4e6 cells over the extent", cells <= MAX_GRID_CELLS as f64, self.cell_m)?;
        check("threshold_kgpm2", "> 0", self.threshold_kgpm2 > 0.0, self.threshold_kgpm2)?;
        check("rate_hz", "in (0, 100]", self.rate_hz > 0.0 && self.rate_hz <= 100.0, self.rate_hz)?;
        check("mean_line_smoothing_m", ">= 0", self.mean_line_smoothing_m >= 0.0, self.mean_line_smoothing_m)?;
        for &t in &self.compare_thresholds_kgpm2 {
            check("compare_thresholds_kgpm2", "> 0 each", t > 0.0, t)?;
        }
        self.photo.validate().map_err(ObserverError::Photo)?;
        Ok(())
    }
}
