//! Properties of the setpoint guard, the last line before the vehicle, over arbitrary event
//! streams: setpoints with any values (NaN, infinities, huge, tiny, negative zero), at any times
//! (late, early, repeated, non-finite), ticks in and out of GUIDED, in every
//! setpoint frame and under any valid limits. Whatever comes in, what goes out is finite and
//! within the limits; a stream that stops ends in one zero in GUIDED and silence; a rejected
//! setpoint is never passed on.
use mavlink_bridge::frames::SetpointFrame;
use mavlink_bridge::guard::{GuardParams, OutputKind, SetpointGuard};
use proptest::prelude::*;

#[derive(Debug, Clone)]
enum Ev {
    Setpoint {
        dt_s: f64,
        linear: [f64; 3],
        wz: f64,
    },
    Tick {
        dt_s: f64,
        guided: bool,
    },
    /// A time from a broken clock: non-finite (a clock going backwards has its own unit tests).
    BadTime {
        t_s: f64,
        tick: bool,
    },
}

fn any_value() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -5.0..5.0f64,
        2 => -100.0..100.0f64,
        1 => any::<f64>(),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(-0.0),
    ]
}

fn event() -> impl Strategy<Value = Ev> {
    prop_oneof![
        3 => (0.0..0.3f64, [any_value(), any_value(), any_value()], any_value()).prop_map(|(dt_s, linear, wz)| Ev::Setpoint { dt_s, linear, wz }),
        6 => (prop_oneof![4 => 0.0..0.06f64, 1 => 0.3..2.0f64], prop::bool::weighted(0.8)).prop_map(|(dt_s, guided)| Ev::Tick { dt_s, guided }),
        1 => (prop_oneof![Just(f64::NAN), Just(f64::NEG_INFINITY), Just(f64::INFINITY)], any::<bool>())
            .prop_map(|(t_s, tick)| Ev::BadTime { t_s, tick }),
    ]
}

fn params() -> impl Strategy<Value = GuardParams> {
    (0.05..3.0f64, 0.1..50.0f64, 0.1..50.0f64, 0.05..20.0f64, 2.5..100.0f64).prop_map(|(timeout_s, h, v, y, r)| GuardParams {
        timeout_s,
        max_horizontal_mps: h,
        max_vertical_mps: v,
        max_yaw_rate_radps: y,
        stream_rate_hz: r,
    })
}

fn frame() -> impl Strategy<Value = SetpointFrame> {
    prop::sample::select(vec![SetpointFrame::LocalNed, SetpointFrame::LocalOffsetNed, SetpointFrame::BodyNed, SetpointFrame::BodyOffsetNed])
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

    #[test]
    fn what_reaches_the_vehicle_is_finite_within_limits_and_stops_with_the_setpoints(
        p in params(), f in frame(), events in prop::collection::vec(event(), 1..200),
    ) {
        let mut g = SetpointGuard::new(p.clone(), f).expect("valid parameters");
        let eps = 1e-9;
        let mut now = 100.0;
        // newest accepted or rejected setpoint time (on the good clock), and whether it was rejected
        let mut last_sp: Option<(f64, bool)> = None;
        let mut tripped_since_sp = false;
        // a setpoint came and its stream has not yet timed out (the model of the guard's stream)
        let mut live = false;
        for ev in events {
            match ev {
                Ev::Setpoint { dt_s, linear, wz } => {
                    now += dt_s;
                    let r = g.on_setpoint(now, linear, wz);
                    let finite = linear.iter().all(|x| x.is_finite()) && wz.is_finite();
                    if !finite {
                        prop_assert!(r.is_err(), "a non-finite setpoint was accepted: {:?} {}", linear, wz);
                    }
                    last_sp = Some((now, r.is_err()));
                    tripped_since_sp = false;
                    live = true;
                }
                Ev::BadTime { t_s, tick } => {
                    if tick {
                        prop_assert!(g.tick(t_s, true).is_none());
                    } else {
                        prop_assert!(g.on_setpoint(t_s, [1.0, 0.0, 0.0], 0.0).is_err());
                    }
                }
                Ev::Tick { dt_s, guided } => {
                    now += dt_s;
                    let out = g.tick(now, guided);
                    // a stream past its timeout ends now: with the one zero in GUIDED, silently outside
                    let timed_out = live && last_sp.is_some_and(|(t, _)| now - t >= p.timeout_s);
                    if timed_out {
                        live = false;
                        prop_assert_eq!(out.map(|o| o.kind), guided.then_some(OutputKind::WatchdogZero), "a stream timing out (guided {})", guided);
                    }
                    if !live && !timed_out {
                        prop_assert!(out.is_none(), "output without a live stream: {:?}", out);
                    }
                    let Some(out) = out else { continue };
                    let s = out.setpoint;
                    prop_assert!([s.vx, s.vy, s.vz, s.yaw_rate].iter().all(|x| x.is_finite()), "non-finite output {:?}", s);
                    prop_assert!(s.vx.hypot(s.vy) <= p.max_horizontal_mps + eps, "horizontal {} > {}", s.vx.hypot(s.vy), p.max_horizontal_mps);
                    prop_assert!(s.vz.abs() <= p.max_vertical_mps + eps, "vertical {} > {}", s.vz, p.max_vertical_mps);
                    prop_assert!(s.yaw_rate.abs() <= p.max_yaw_rate_radps + eps, "yaw rate {} > {}", s.yaw_rate, p.max_yaw_rate_radps);
                    let (t_sp, rejected) = last_sp.expect("nothing is sent before the first setpoint");
                    prop_assert!(!tripped_since_sp, "output after a watchdog trip without a new setpoint");
                    let zero = s.vx == 0.0 && s.vy == 0.0 && s.vz == 0.0 && s.yaw_rate == 0.0;
                    if rejected {
                        prop_assert!(zero, "a rejected setpoint was followed by {:?}", s);
                    }
                    match out.kind {
                        OutputKind::WatchdogZero => {
                            prop_assert!(guided && zero, "watchdog output {:?} (guided {})", s, guided);
                            prop_assert!(now - t_sp >= p.timeout_s - eps, "watchdog after {} s < timeout {}", now - t_sp, p.timeout_s);
                            tripped_since_sp = true;
                        }
                        OutputKind::Stream => {
                            prop_assert!(now - t_sp < p.timeout_s + eps, "streamed a setpoint {} s old (timeout {})", now - t_sp, p.timeout_s);
                        }
                    }
                }
            }
        }
    }
}
