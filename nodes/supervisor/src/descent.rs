//! The descending phase's pieces, each a pure function or a small accumulator with the clock
//! passed in: the plume box from `smoke/detections`, the search spiral, the flow survey, the
//! yaw toward upwind (wrapped across ±π) and the box-guided descent (DESIGN §4, the authors'
//! simulation values). [`crate::supervisor`] calls them per state.
use std::collections::VecDeque;

use plume_frames::wrap_pi;
use plume_interfaces::vision_msgs::Detection2DArray;

use crate::params::{AlignParams, DescendParams, ReacquireParams, SurveyParams};

/// The plume's box in the image: centre and size as fractions of the image (x right, y down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlumeBox {
    pub cx: f64,
    pub cy: f64,
    pub w: f64,
    pub h: f64,
    pub score: f64,
    pub stamp_ns: i64,
}

impl PlumeBox {
    /// Horizontal image error, right positive (DESIGN §3's eh).
    pub fn eh(&self) -> f64 {
        self.cx - 0.5
    }

    /// Vertical image error, up positive (ev).
    pub fn ev(&self) -> f64 {
        0.5 - self.cy
    }
}

/// The best-scoring detection of at least `min_score` with a usable box
/// (`Detection2DArray::best`, the box `smoke_flow` measures in), as fractions of an image of
/// `width` x `height` px.
pub fn best_box(d: &Detection2DArray, width: u32, height: u32, min_score: f64) -> Option<PlumeBox> {
    if width == 0 || height == 0 {
        return None;
    }
    let (w, h) = (f64::from(width), f64::from(height));
    d.best(min_score).map(|det| {
        let b = &det.bbox;
        PlumeBox {
            cx: b.center.position.x / w,
            cy: b.center.position.y / h,
            w: b.size_x / w,
            h: b.size_y / h,
            score: det.score(),
            stamp_ns: d.header.stamp.as_nanos(),
        }
    })
}

/// Below this distance from the spiral's centre the search flies straight out, m.
const SPIRAL_CORE_M: f64 = 1.0;

/// The search's ENU horizontal velocity at `pos` for an outward spiral about `centre`: along
/// the circle through `pos` (counter-clockwise) plus the outward drift that moves it
/// `spacing_m` per turn, at `speed_mps` in all — an Archimedean spiral flown at constant speed.
pub fn spiral_velocity(pos: [f64; 2], centre: [f64; 2], speed_mps: f64, spacing_m: f64) -> [f64; 2] {
    let (dx, dy) = (pos[0] - centre[0], pos[1] - centre[1]);
    let r = dx.hypot(dy);
    if r < SPIRAL_CORE_M {
        return [speed_mps, 0.0];
    }
    let (er, et) = ([dx / r, dy / r], [-dy / r, dx / r]);
    let k = spacing_m / (2.0 * std::f64::consts::PI * r);
    let v = [et[0] + k * er[0], et[1] + k * er[1]];
    let n = v[0].hypot(v[1]);
    [speed_mps * v[0] / n, speed_mps * v[1] / n]
}

/// The flow survey: the directions of travel `smoke/flow` gives (ENU, rad) since it began.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Survey {
    started_ns: Option<i64>,
    samples: VecDeque<(i64, f64)>,
}

/// The survey's figures now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurveyFigures {
    pub samples: usize,
    /// From the first sample to the newest, s.
    pub span_s: f64,
    /// Circular mean of the directions, ENU rad (NaN without samples).
    pub mean_rad: f64,
    /// Mean resultant length in [0, 1].
    pub stability: f64,
}

impl Survey {
    pub fn start(&mut self, now_ns: i64) {
        self.started_ns = Some(now_ns);
        self.samples.clear();
    }

    /// A direction of travel (`SmokeFlow.direction_enu_rad`, stamped); NaN (no height, heading
    /// or camera_info yet) and samples from before the survey are not counted.
    pub fn add(&mut self, stamp_ns: i64, direction_enu_rad: f64) -> bool {
        if !direction_enu_rad.is_finite() || self.started_ns.is_none_or(|t| stamp_ns < t) {
            return false;
        }
        self.samples.push_back((stamp_ns, direction_enu_rad));
        true
    }

    pub fn figures(&self) -> SurveyFigures {
        let n = self.samples.len();
        let (s, c) = self.samples.iter().fold((0.0, 0.0), |(s, c), (_, a)| (s + a.sin(), c + a.cos()));
        let span_s = match (self.samples.front(), self.samples.back()) {
            (Some(a), Some(b)) => (b.0 - a.0) as f64 * 1e-9,
            _ => 0.0,
        };
        SurveyFigures { samples: n, span_s, mean_rad: if n > 0 { s.atan2(c) } else { f64::NAN }, stability: if n > 0 { s.hypot(c) / n as f64 } else { 0.0 } }
    }

    /// The mean direction when enough samples over enough time agree enough (`p`).
    pub fn stable(&self, p: &SurveyParams) -> Option<f64> {
        let f = self.figures();
        (f.samples >= p.min_samples as usize && f.span_s + 1e-9 >= p.min_time_s && f.stability >= p.min_stability).then_some(f.mean_rad)
    }

    /// Seconds since the survey began.
    pub fn elapsed_s(&self, now_ns: i64) -> f64 {
        self.started_ns.map_or(0.0, |t| (now_ns - t) as f64 * 1e-9)
    }
}

/// The heading that faces against the smoke's direction of travel (toward its source).
pub fn upwind_of(direction_of_travel_rad: f64) -> f64 {
    wrap_pi(direction_of_travel_rad + std::f64::consts::PI)
}

/// Yaw rate toward `target_rad` from `yaw_rad` (ENU, CCW positive), the shorter way round:
/// `yaw_rate_radps`, `fine_yaw_rate_radps` within `fine_within_rad`, none within `tolerance_rad`.
pub fn yaw_rate(yaw_rad: f64, target_rad: f64, p: &AlignParams) -> f64 {
    let e = wrap_pi(target_rad - yaw_rad);
    if e.abs() <= p.tolerance_rad {
        0.0
    } else if e.abs() <= p.fine_within_rad {
        p.fine_yaw_rate_radps.copysign(e)
    } else {
        p.yaw_rate_radps.copysign(e)
    }
}

/// Facing `target_rad` within the tolerance.
pub fn aligned(yaw_rad: f64, target_rad: f64, p: &AlignParams) -> bool {
    wrap_pi(target_rad - yaw_rad).abs() <= p.tolerance_rad
}

/// Horizontal body-frame velocity (forward, left, 0) that brings the box to the middle of the
/// frame: forward = ev·gain, left = −eh·gain.
pub fn centre_on_box(b: &PlumeBox, gain: f64) -> [f64; 3] {
    [b.ev() * gain, -b.eh() * gain, 0.0]
}

/// The descent's body-frame velocity (forward, left, up), m/s, at `height_m` above home with
/// the newest fresh box: above `guided_above_m` the box steers (forward = (ev − box_ev)·gain,
/// left = −eh·gain: the box is held near the top-centre of the frame); below it the box steers
/// too with `steer_when_low`, else the vehicle goes straight down; without a box, straight down.
/// With `gain_per_m` > 0 the image errors are first turned into metres on the ground at
/// `height_m` (the footprint of the camera looking straight down) and steer at `gain_per_m`.
/// With `over_box_within` < 1 the descent slows to a hover while the point straight below is
/// off the box's middle (the plume swings across faster than the vehicle follows), and while it
/// is slowed and the box spans the image's height the vehicle moves forward at up to
/// `chase_mps` (the supervisor's `chase_upwind_mps` once it faces upwind, where the plume
/// swings less; 0 when the survey gave up and the heading is not upwind).
pub fn descent_velocity(b: Option<&PlumeBox>, height_m: f64, p: &DescendParams, chase_mps: f64) -> [f64; 3] {
    let (kf, kl) = if p.gain_per_m > 0.0 {
        let across = |fov_deg: f64| 2.0 * height_m.max(0.0) * (fov_deg.to_radians() / 2.0).tan();
        (p.gain_per_m * across(p.camera_vfov_deg), p.gain_per_m * across(p.camera_hfov_deg))
    } else {
        (p.gain, p.gain)
    };
    match b {
        Some(b) if height_m > p.guided_above_m || p.steer_when_low => {
            // A box from the top of the image to its bottom (the plume crosses the whole view)
            // has no along-wind place to hold: the metric law then does not move forward.
            let spans = b.cy - b.h / 2.0 <= SPAN_EDGE && b.cy + b.h / 2.0 >= 1.0 - SPAN_EDGE;
            let over = over_box(b, p.over_box_within);
            let forward = if p.gain_per_m > 0.0 && spans { chase_mps * (1.0 - over) } else { (b.ev() - p.box_ev) * kf };
            [forward, -b.eh() * kl, -p.descent_mps * over]
        }
        _ => [0.0, 0.0, -p.descent_mps],
    }
}

/// REACQUIRE's body-frame velocity (forward, left, up): climbing at `climb_mps`, forward at
/// `upwind_mps`, and, when the last box did not lie under the vehicle, toward the side of the
/// image it was last seen on at `toward_last_mps` (the plume left the view there). `turned_rad`:
/// how far the vehicle has yawed since that box was seen (left positive), so the side is turned
/// into today's body axes.
pub fn reacquire_velocity(last: Option<&PlumeBox>, turned_rad: f64, p: &ReacquireParams, upwind_mps: f64) -> [f64; 3] {
    let Some(b) = last.filter(|b| !under(b) && turned_rad.is_finite()) else {
        return [upwind_mps, 0.0, p.climb_mps];
    };
    let (f, l) = (b.ev(), -b.eh());
    let n = f.hypot(l);
    let (sin, cos) = (-turned_rad).sin_cos();
    let (f, l) = ((f * cos - l * sin) / n, (f * sin + l * cos) / n);
    [f * p.toward_last_mps + upwind_mps, l * p.toward_last_mps, p.climb_mps]
}

/// The box lies under the vehicle: the image's centre is within its width.
pub fn under(b: &PlumeBox) -> bool {
    b.eh().abs() <= b.w / 2.0
}

/// The share of the descent speed to fly with the box at `b`: 1 while the point straight below
/// (the image's centre) lies within the middle `within` of the box's width, falling linearly
/// to 0 at the box's side and beyond it; 1 everywhere when `within` is 1 or more.
fn over_box(b: &PlumeBox, within: f64) -> f64 {
    let half = b.w / 2.0;
    let inner = half * within;
    if within >= 1.0 || half <= inner {
        return 1.0;
    }
    ((half - b.eh().abs()) / (half - inner)).clamp(0.0, 1.0)
}

/// A box edge within this fraction of the image's edge touches it.
const SPAN_EDGE: f64 = 0.02;

#[cfg(test)]
mod tests {
    use std::f64::consts::PI;

    use plume_interfaces::builtin_interfaces::Time;
    use plume_interfaces::std_msgs::Header;
    use plume_interfaces::vision_msgs::{BoundingBox2D, Detection2D, ObjectHypothesis, ObjectHypothesisWithPose, Point2D, Pose2D};

    use super::*;

    fn det(cx: f64, cy: f64, w: f64, h: f64, score: f64) -> Detection2D {
        Detection2D {
            results: vec![ObjectHypothesisWithPose { hypothesis: ObjectHypothesis { class_id: "smoke".into(), score }, ..Default::default() }],
            bbox: BoundingBox2D { center: Pose2D { position: Point2D { x: cx, y: cy }, theta: 0.0 }, size_x: w, size_y: h },
            ..Default::default()
        }
    }

    #[test]
    fn the_best_box_above_the_score_as_fractions_of_the_image() {
        let d = Detection2DArray {
            header: Header::new(Time::from_nanos(7), "camera"),
            detections: vec![
                det(320.0, 240.0, 64.0, 48.0, 0.5),
                det(160.0, 120.0, 320.0, 240.0, 0.9),
                det(10.0, 10.0, 5.0, 5.0, 0.2),
                det(f64::NAN, 1.0, 1.0, 1.0, 0.99),
            ],
        };
        let b = best_box(&d, 640, 480, 0.4).unwrap();
        assert_eq!((b.cx, b.cy, b.w, b.h, b.score, b.stamp_ns), (0.25, 0.25, 0.5, 0.5, 0.9, 7));
        assert_eq!((b.eh(), b.ev()), (-0.25, 0.25));
        assert!(best_box(&d, 640, 480, 0.95).is_none(), "the NaN box never counts");
        assert!(best_box(&d, 0, 480, 0.4).is_none(), "unknown image size");
    }

    #[test]
    fn the_spiral_keeps_its_speed_and_opens_by_its_spacing_per_turn() {
        let (speed, spacing) = (2.0, 20.0);
        let mut p = [0.0, 0.0];
        let dt = 0.05;
        let (mut angle, mut last) = (0.0f64, 0.0f64);
        let mut radius_at_turn = Vec::new();
        for _ in 0..40_000 {
            let v = spiral_velocity(p, [0.0, 0.0], speed, spacing);
            assert!((v[0].hypot(v[1]) - speed).abs() < 1e-9);
            p = [p[0] + v[0] * dt, p[1] + v[1] * dt];
            let a = p[1].atan2(p[0]);
            angle += wrap_pi(a - last);
            last = a;
            if angle >= 2.0 * PI * (radius_at_turn.len() + 1) as f64 {
                radius_at_turn.push(p[0].hypot(p[1]));
            }
        }
        assert!(radius_at_turn.len() >= 4, "{radius_at_turn:?}");
        for w in radius_at_turn.windows(2).skip(1) {
            assert!((w[1] - w[0] - spacing).abs() < 0.5, "turns {radius_at_turn:?}");
        }
    }

    fn survey_params() -> SurveyParams {
        SurveyParams { min_samples: 10, min_time_s: 10.0, max_time_s: 30.0, min_stability: 0.8, hold_box: true }
    }

    #[test]
    fn the_survey_needs_its_samples_its_time_and_agreement_and_averages_across_pi() {
        let mut s = Survey::default();
        s.start(0);
        assert!(!s.add(1, f64::NAN), "NaN not counted");
        // ten samples 1.2 s apart either side of ±π: the mean is π, not 0
        for k in 0..10 {
            let a = if k % 2 == 0 { PI - 0.1 } else { -PI + 0.1 };
            assert!(s.add(k * 1_200_000_000, a));
            if k < 9 {
                assert_eq!(s.stable(&survey_params()), None, "{k}: too few or too short");
            }
        }
        let mean = s.stable(&survey_params()).unwrap();
        assert!(wrap_pi(mean - PI).abs() < 1e-9, "{mean}");
        assert!((upwind_of(mean)).abs() < 1e-9);
        // opposite directions: never stable however many
        let mut t = Survey::default();
        t.start(0);
        for k in 0..40 {
            t.add(k * 500_000_000, if k % 2 == 0 { 0.0 } else { PI });
        }
        assert!(t.figures().stability < 1e-9);
        assert_eq!(t.stable(&survey_params()), None);
        // samples stamped before the survey began are old flow
        let mut u = Survey::default();
        u.start(5_000_000_000);
        assert!(!u.add(4_000_000_000, 0.3));
    }

    #[test]
    fn yaw_turns_the_short_way_across_pi_and_slows_near_the_heading() {
        let p = AlignParams { yaw_rate_radps: 0.2, fine_yaw_rate_radps: 0.04, fine_within_rad: 0.5, tolerance_rad: 0.05 };
        // from 170° to −170°: 20° counter-clockwise across ±π
        assert_eq!(yaw_rate(170f64.to_radians(), (-170f64).to_radians(), &p), 0.04);
        assert_eq!(yaw_rate((-170f64).to_radians(), 170f64.to_radians(), &p), -0.04);
        assert_eq!(yaw_rate(3.0, -2.0, &p), 0.2, "1.28 rad the short way, counter-clockwise");
        assert_eq!(yaw_rate(0.0, 1.0, &p), 0.2);
        assert_eq!(yaw_rate(0.0, -0.3, &p), -0.04);
        assert_eq!(yaw_rate(PI - 0.01, -PI + 0.01, &p), 0.0, "0.02 rad apart across ±π");
        assert!(aligned(PI - 0.01, -PI + 0.01, &p));
        assert!(!aligned(0.0, PI, &p));
        // flown at these rates it arrives and stays
        let (mut yaw, target, dt) = (2.5f64, -2.9f64, 0.05);
        for _ in 0..2000 {
            yaw = wrap_pi(yaw + yaw_rate(yaw, target, &p) * dt);
        }
        assert!(aligned(yaw, target, &p), "{yaw}");
    }

    #[test]
    fn the_descent_steers_by_the_box_above_its_height_and_goes_straight_down_below() {
        let mut p = DescendParams {
            guided_above_m: 15.0,
            steer_when_low: false,
            tracking_height_m: 6.5,
            descent_mps: 3.0,
            box_ev: 0.10,
            gain: 5.0,
            gain_per_m: 0.0,
            box_lost_s: 1.0,
            ..DescendParams::default()
        };
        let held = PlumeBox { cx: 0.5, cy: 0.4, w: 0.3, h: 0.3, score: 0.9, stamp_ns: 0 };
        let v = descent_velocity(Some(&held), 30.0, &p, 0.0);
        assert!(v[0].abs() < 1e-12 && v[1].abs() < 1e-12 && v[2] == -3.0, "the box where it is held: down only, {v:?}");
        let ahead_right = PlumeBox { cx: 0.7, cy: 0.2, ..held };
        let v = descent_velocity(Some(&ahead_right), 30.0, &p, 0.0);
        assert!((v[0] - 1.0).abs() < 1e-9 && (v[1] + 1.0).abs() < 1e-9, "forward 1, right 1: {v:?}");
        assert_eq!(descent_velocity(Some(&ahead_right), 10.0, &p, 0.0), [0.0, 0.0, -3.0], "the authors' law: straight down when low");
        assert_eq!(descent_velocity(None, 30.0, &p, 0.0), [0.0, 0.0, -3.0]);
        p.steer_when_low = true;
        assert_eq!(descent_velocity(Some(&ahead_right), 10.0, &p, 0.0), descent_velocity(Some(&ahead_right), 30.0, &p, 0.0));
        assert_eq!(descent_velocity(None, 10.0, &p, 0.0), [0.0, 0.0, -3.0], "no box when low: straight down");
        let c = centre_on_box(&ahead_right, 5.0);
        assert!((c[0] - 1.5).abs() < 1e-9 && (c[1] + 1.0).abs() < 1e-9 && c[2] == 0.0, "toward the box, height kept: {c:?}");
        assert_eq!(centre_on_box(&PlumeBox { cx: 0.5, cy: 0.5, ..held }, 5.0), [0.0, 0.0, 0.0]);
    }

    #[test]
    fn in_metres_the_same_offset_on_the_ground_steers_the_same_at_any_height() {
        let p = DescendParams { gain_per_m: 0.5, camera_hfov_deg: 90.0, camera_vfov_deg: 90.0, over_box_within: 1.0, ..DescendParams::default() };
        // 90° fields of view: the footprint is 2·h across, so eh = 0.1 is 0.2·h metres off
        let right = PlumeBox { cx: 0.6, cy: 0.4, w: 0.2, h: 0.3, score: 0.9, stamp_ns: 0 };
        for (h, metres) in [(40.0, 8.0), (10.0, 2.0)] {
            let v = descent_velocity(Some(&right), h, &p, 0.0);
            assert!((v[1] + 0.5 * metres).abs() < 1e-9 && v[0].abs() < 1e-9 && v[2] == -3.0, "{h} m up: {v:?}");
            let off = PlumeBox { cx: 0.5 + metres / (2.0 * h), ..right };
            assert!((descent_velocity(Some(&off), h, &p, 0.0)[1] + 0.5 * metres).abs() < 1e-9, "{metres} m off at {h} m up");
        }
        // ahead: forward by the ground distance from where the box is held (cy 0.40)
        let ahead = PlumeBox { cx: 0.5, cy: 0.2, ..right };
        assert!((descent_velocity(Some(&ahead), 20.0, &p, 0.0)[0] - 0.5 * 0.2 * 40.0).abs() < 1e-9);
        // a box from the top of the image to its bottom: no along-wind place to hold, no forward
        let across = PlumeBox { cx: 0.6, cy: 0.5, w: 0.2, h: 1.0, ..right };
        let v = descent_velocity(Some(&across), 20.0, &p, 0.0);
        assert!(v[0] == 0.0 && (v[1] + 0.5 * 0.1 * 40.0).abs() < 1e-9, "{v:?}");
        // the authors' law holds it at cy 0.40 even then (backward at 0.1·gain)
        let authors = DescendParams { gain_per_m: 0.0, ..p };
        assert!((descent_velocity(Some(&across), 20.0, &authors, 0.0)[0] + 0.5).abs() < 1e-9);
        assert_eq!(descent_velocity(None, 20.0, &p, 0.0), [0.0, 0.0, -3.0]);
    }

    #[test]
    fn the_descent_hovers_off_the_box_and_then_moves_upwind() {
        let p = DescendParams::default();
        assert_eq!((p.over_box_within, p.chase_upwind_mps), (0.5, 1.0));
        // a box 0.4 wide spanning the image's height: its middle half is |eh| <= 0.1
        let at = |cx: f64| descent_velocity(Some(&PlumeBox { cx, cy: 0.5, w: 0.4, h: 1.0, score: 0.9, stamp_ns: 0 }), 30.0, &p, p.chase_upwind_mps);
        for cx in [0.5, 0.45, 0.6] {
            assert_eq!((at(cx)[0], at(cx)[2]), (0.0, -3.0), "over the box's middle: full descent, not forward ({cx})");
        }
        let v = at(0.65);
        assert!((v[2] + 1.5).abs() < 1e-9 && (v[0] - 0.5).abs() < 1e-9, "halfway to its side: half the descent, half the chase: {v:?}");
        for cx in [0.7, 0.9, 0.05] {
            let v = at(cx);
            assert!(v[2].abs() < 1e-9 && (v[0] - 1.0).abs() < 1e-9, "at or past its side: hover and move upwind ({cx}): {v:?}");
            assert!(v[1] * (cx - 0.5) < 0.0, "still steering toward it: {v:?}");
        }
        let b = PlumeBox { cx: 0.9, cy: 0.5, w: 0.4, h: 1.0, score: 0.9, stamp_ns: 0 };
        assert_eq!(descent_velocity(Some(&b), 30.0, &p, 0.0)[0], 0.0, "no chase when the heading is not upwind");
        // a box whose top edge is in view holds its place along the wind as before: no chase
        let short = PlumeBox { cx: 0.8, cy: 0.6, w: 0.2, h: 0.6, score: 0.9, stamp_ns: 0 };
        let plain = DescendParams { over_box_within: 1.0, ..p.clone() };
        let v = descent_velocity(Some(&short), 30.0, &p, 0.0);
        assert!(v[0] == descent_velocity(Some(&short), 30.0, &plain, 0.0)[0] && v[2].abs() < 1e-9, "{v:?}");
        // within 1: descend wherever the box is
        assert_eq!(descent_velocity(Some(&PlumeBox { cx: 0.95, ..short }), 30.0, &plain, 0.0)[2], -3.0);
    }

    #[test]
    fn a_box_is_under_the_vehicle_while_the_image_centre_is_within_its_width() {
        let b = PlumeBox { cx: 0.69, cy: 0.5, w: 0.4, h: 1.0, score: 0.9, stamp_ns: 0 };
        assert!(under(&b) && under(&PlumeBox { cx: 0.31, ..b }));
        assert!(!under(&PlumeBox { cx: 0.71, ..b }) && !under(&PlumeBox { cx: 0.29, ..b }) && !under(&PlumeBox { cx: 0.98, w: 0.04, ..b }));
    }

    #[test]
    fn reacquiring_climbs_toward_where_the_box_was_last_and_upwind() {
        let p = ReacquireParams::default();
        let close = |a: [f64; 3], b: [f64; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9);
        let left = PlumeBox { cx: 0.02, cy: 0.5, w: 0.04, h: 0.5, score: 0.9, stamp_ns: 0 };
        let v = reacquire_velocity(Some(&left), 0.0, &p, 1.0);
        assert!(close(v, [1.0, 2.5, 1.5]), "left at full speed, upwind, climbing: {v:?}");
        let ahead_right = PlumeBox { cx: 0.9, cy: 0.1, ..left };
        let d = 2.5 / 2f64.sqrt();
        assert!(close(reacquire_velocity(Some(&ahead_right), 0.0, &p, 0.0), [d, -d, 1.5]));
        // seen on the left, then turned left a quarter: that side is ahead now
        assert!(close(reacquire_velocity(Some(&left), std::f64::consts::FRAC_PI_2, &p, 0.0), [2.5, 0.0, 1.5]));
        // no side: no box, a box under the vehicle, an unknown turn
        assert_eq!(reacquire_velocity(None, 0.0, &p, 1.0), [1.0, 0.0, 1.5]);
        assert_eq!(reacquire_velocity(Some(&PlumeBox { cx: 0.55, cy: 0.4, w: 0.3, ..left }), 0.0, &p, 1.0), [1.0, 0.0, 1.5]);
        assert_eq!(reacquire_velocity(Some(&left), f64::NAN, &p, 0.0), [0.0, 0.0, 1.5]);
    }
}
