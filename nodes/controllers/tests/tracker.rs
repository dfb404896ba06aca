//! The PID tracker's logic driven directly: tracking, smoke lost, no input, bad input, parameters.
use plume_controller::params::ControllerParams;
use plume_controller::pid::BodyVelocity;
use plume_controller::tracker::{InputError, Status, Tracker};
use plume_interfaces::builtin_interfaces::Time;
use plume_interfaces::plume_msgs::SmokeSegment;
use plume_interfaces::sensor_msgs::Image;
use plume_interfaces::std_msgs::Header;
use plume_runtime::NodeParams;

const S: i64 = 1_000_000_000;

fn seg(t_ns: i64, cx: f32, cy: f32, valid: bool) -> SmokeSegment {
    SmokeSegment {
        header: Header::new(Time::from_nanos(t_ns), "camera"),
        valid,
        area_px: if valid { 5000 } else { 0 },
        area_fraction: if valid { 5000.0 / 307_200.0 } else { 0.0 },
        centroid_x: cx,
        centroid_y: cy,
        eh: cx - 0.5,
        ev: 0.5 - cy,
        confidence: 0.8,
        image_width: 640,
        image_height: 480,
    }
}

fn mask(side: u32, fill: u8) -> Image {
    Image {
        header: Header::default(),
        height: side,
        width: side,
        encoding: "mono8".into(),
        is_bigendian: 0,
        step: side,
        data: vec![fill; (side * side) as usize],
    }
}

fn close(a: BodyVelocity, b: BodyVelocity) -> bool {
    (a.forward_mps - b.forward_mps).abs() < 1e-6 && (a.left_mps - b.left_mps).abs() < 1e-6 && (a.up_mps - b.up_mps).abs() < 1e-6
}

#[test]
fn tracks_a_valid_segment_with_the_authors_gains() {
    let mut t = Tracker::new(ControllerParams::default());
    t.on_segment(&seg(10 * S, 0.7, 0.4, true)).unwrap();
    let s = t.step(10 * S + S / 20);
    assert_eq!(s.status, Status::Tracking);
    // eh = 0.2 → left −0.6; ev = 0.1 → up 0.5; forward 1.
    assert!(close(s.command, BodyVelocity { forward_mps: 1.0, left_mps: -0.6, up_mps: 0.5 }), "{s:?}");
    assert!((s.eh - 0.2).abs() < 1e-6 && (s.ev - 0.1).abs() < 1e-6);
}

#[test]
fn smoke_lost_goes_slow_forward_on_the_last_estimate_however_long_and_recovers() {
    let p = ControllerParams::default();
    let mut t = Tracker::new(p.clone());
    t.on_segment(&seg(10 * S, 0.3, 0.5, true)).unwrap();
    let tracking = t.step(10 * S).command;
    t.on_segment(&seg(10 * S + S / 30, 0.0, 0.0, false)).unwrap();
    let lost = t.step(10 * S + S / 30 + S / 4);
    assert!(matches!(lost.status, Status::Lost { for_s } if (for_s - 0.25).abs() < 1e-6), "{lost:?}");
    assert!(close(lost.command, BodyVelocity { forward_mps: p.lost.forward_mps, left_mps: tracking.left_mps, up_mps: tracking.up_mps }), "{lost:?}");
    // Invalid segments keep coming: past the authors' 2 s it still goes slow forward (ending the
    // run is the supervisor's call).
    for k in 2..=70 {
        t.on_segment(&seg(10 * S + k * S / 30, 0.0, 0.0, false)).unwrap();
    }
    let late = t.step(10 * S + 70 * S / 30);
    assert!(matches!(late.status, Status::Lost { for_s } if (for_s - 69.0 / 30.0).abs() < 1e-6), "{late:?}");
    assert_eq!(late.command, lost.command);
    // Smoke again: tracking on the new estimate.
    t.on_segment(&seg(13 * S, 0.5, 0.3, true)).unwrap();
    let back = t.step(13 * S);
    assert_eq!(back.status, Status::Tracking);
    assert!(close(back.command, BodyVelocity { forward_mps: 1.0, left_mps: 0.0, up_mps: 1.0 }), "{back:?}");
}

#[test]
fn lost_without_keeping_the_estimate_only_moves_forward() {
    let mut p = ControllerParams::default();
    p.lost.keep_last_estimate = false;
    let mut t = Tracker::new(p);
    t.on_segment(&seg(S, 0.9, 0.1, true)).unwrap();
    t.on_segment(&seg(S + S / 30, 0.0, 0.0, false)).unwrap();
    assert_eq!(t.step(S + S / 10).command, BodyVelocity { forward_mps: 0.5, left_mps: 0.0, up_mps: 0.0 });
}

#[test]
fn smoke_never_seen_counts_as_lost_from_the_first_segment() {
    let mut t = Tracker::new(ControllerParams::default());
    t.on_segment(&seg(5 * S, 0.0, 0.0, false)).unwrap();
    let s = t.step(5 * S + S / 2);
    assert!(matches!(s.status, Status::Lost { .. }), "{s:?}");
    assert_eq!(s.command, BodyVelocity { forward_mps: 0.5, left_mps: 0.0, up_mps: 0.0 });
    assert_eq!((s.eh, s.ev), (0.0, 0.0));
}

#[test]
fn no_input_or_stale_input_hovers() {
    let mut t = Tracker::new(ControllerParams::default());
    assert_eq!(t.step(S).status, Status::NoInput);
    assert_eq!(t.step(S).command, BodyVelocity::default());
    t.on_segment(&seg(S, 0.6, 0.5, true)).unwrap();
    assert_eq!(t.step(S + S / 2).status, Status::Tracking, "0.5 s old is still fresh");
    let stale = t.step(S + S / 2 + 1);
    assert_eq!(stale.status, Status::NoInput);
    assert_eq!(stale.command, BodyVelocity::default());
}

#[test]
fn malformed_segments_are_refused_and_change_nothing() {
    let mut t = Tracker::new(ControllerParams::default());
    t.on_segment(&seg(S, 0.6, 0.5, true)).unwrap();
    let before = t.step(S);
    let mut bad = Vec::new();
    bad.push(seg(2 * S, f32::NAN, 0.5, true));
    bad.push(seg(2 * S, 1.5, 0.5, true));
    let mut s = seg(2 * S, 0.2, 0.5, true);
    s.eh = 0.3;
    bad.push(s);
    let mut s = seg(2 * S, 0.2, 0.5, true);
    s.image_width = 0;
    bad.push(s);
    let mut s = seg(2 * S, 0.2, 0.5, true);
    s.area_fraction = f32::INFINITY;
    bad.push(s);
    bad.push(seg(S / 2, 0.2, 0.5, true));
    for b in &bad {
        let e = t.on_segment(b).unwrap_err();
        assert!(matches!(e, InputError::Segment(_)), "{e}");
        assert!(e.to_string().starts_with("smoke/segment: "), "{e}");
        assert_eq!(t.step(S), before, "{e}");
    }
    let e = t.on_segment(&seg(S / 2, 0.2, 0.5, true)).unwrap_err().to_string();
    assert!(e.contains("older than the newest"), "{e}");
    // An invalid segment's centroid is not looked at.
    t.on_segment(&seg(3 * S, f32::NAN, f32::NAN, false)).unwrap();
}

#[test]
fn masks_are_checked() {
    let t = Tracker::new(ControllerParams::default());
    t.check_mask(&mask(320, 0)).unwrap();
    t.check_mask(&mask(320, 255)).unwrap();
    let mut rgb = mask(320, 0);
    rgb.encoding = "rgb8".into();
    let mut short = mask(320, 0);
    short.data.pop();
    let mut step = mask(320, 0);
    step.step = 321;
    let mut grey = mask(320, 0);
    grey.data[1000] = 128;
    for (m, what) in
        [(rgb, "encoding 'rgb8'"), (mask(64, 0), "64x64, expected 320x320"), (short, "102399 data bytes"), (step, "step 321"), (grey, "pixel value 128")]
    {
        let e = t.check_mask(&m).unwrap_err().to_string();
        assert!(e.starts_with("smoke/mask: ") && e.contains(what), "{e}");
    }
}

#[test]
fn parameters_name_the_controller_and_the_hysteresis() {
    let mut p = ControllerParams::default();
    assert!(p.validate().is_ok());
    for name in ["drl", "auto"] {
        p.controller = name.into();
        assert!(p.validate().is_ok(), "{name}: the policy file is checked when the node loads it");
    }
    p.controller = "fuzzy".into();
    assert!(p.validate().unwrap_err().1.contains("'fuzzy'"));
    let mut p = ControllerParams::default();
    p.auto.pid_below = p.auto.drl_above + 0.01;
    assert_eq!(p.validate().unwrap_err().0, "auto.pid_below");
}

#[test]
fn an_input_a_little_late_is_refused_and_one_from_before_a_restart_starts_afresh() {
    let mut t = Tracker::new(ControllerParams::default());
    t.on_segment(&seg(30 * S, 0.3, 0.5, true)).unwrap();
    // 0.5 s older than the newest: out of order
    let e = t.on_segment(&seg(30 * S - S / 2, 0.7, 0.5, true)).unwrap_err();
    assert!(e.to_string().contains("older than the newest"), "{e}");
    assert!(t.step(30 * S + S / 20).eh < 0.0);
    // the clock went back to 2 s (a restarted simulation): the old input is ahead of it, so no
    // input, hover; the new run's segment is taken, and the old estimate is gone
    let s = t.step(2 * S);
    assert_eq!((s.status, s.command), (Status::NoInput, BodyVelocity::default()));
    t.on_segment(&seg(2 * S, 0.7, 0.5, true)).unwrap();
    let s = t.step(2 * S + S / 20);
    assert_eq!(s.status, Status::Tracking);
    assert!(s.eh > 0.19 && s.command.left_mps < 0.0, "{s:?}");
}
