//! The in-plume PID law (DESIGN §3): lateral (left positive) = −Kh·eh, vertical (up positive) =
//! Kv·ev, constant forward speed. The authors' law is proportional only; integral and derivative
//! terms are there for users and are off (0) by default.

/// One PID axis. The integral is clamped to ±`integral_limit` (anti-windup); the derivative is
/// taken on the error between two measurements, so a new setpoint never kicks it.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    pub integral_limit: f64,
    integral: f64,
    last: Option<(f64, f64)>,
}

impl Axis {
    pub fn new(kp: f64, ki: f64, kd: f64, integral_limit: f64) -> Axis {
        Axis { kp, ki, kd, integral_limit, integral: 0.0, last: None }
    }

    /// The output for error `e` measured at `t_s`. Measurements must come in time order; one
    /// with the time of the last (a repeat) or earlier gives the proportional and integral
    /// terms with no new integration and no derivative.
    pub fn update(&mut self, e: f64, t_s: f64) -> f64 {
        let mut deriv = 0.0;
        if let Some((e0, t0)) = self.last {
            let dt = t_s - t0;
            if dt > 0.0 {
                self.integral = (self.integral + e * dt).clamp(-self.integral_limit, self.integral_limit);
                deriv = (e - e0) / dt;
            }
        }
        if self.last.is_none_or(|(_, t0)| t_s > t0) {
            self.last = Some((e, t_s));
        }
        self.kp * e + self.ki * self.integral + self.kd * deriv
    }

    /// Forget the integral and the last measurement (smoke regained after a loss).
    pub fn reset(&mut self) {
        self.integral = 0.0;
        self.last = None;
    }
}

/// A body-frame FLU velocity command, m/s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BodyVelocity {
    pub forward_mps: f64,
    pub left_mps: f64,
    pub up_mps: f64,
}

/// Speed limits (DESIGN §3, the authors' values: 2.5 m/s horizontal, 4 m/s vertical).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    pub forward_mps: f64,
    pub lateral_mps: f64,
    pub vertical_mps: f64,
}

impl Limits {
    pub fn clamp(&self, v: BodyVelocity) -> BodyVelocity {
        BodyVelocity {
            forward_mps: v.forward_mps.clamp(-self.forward_mps, self.forward_mps),
            left_mps: v.left_mps.clamp(-self.lateral_mps, self.lateral_mps),
            up_mps: v.up_mps.clamp(-self.vertical_mps, self.vertical_mps),
        }
    }
}

/// The in-plume PID: errors in, a clamped body-frame command out.
#[derive(Debug, Clone, PartialEq)]
pub struct InPlumePid {
    pub horizontal: Axis,
    pub vertical: Axis,
    pub forward_mps: f64,
    pub limits: Limits,
}

impl InPlumePid {
    /// `eh` = cx − 0.5 (right positive), `ev` = 0.5 − cy (up positive), measured at `t_s`.
    pub fn command(&mut self, eh: f64, ev: f64, t_s: f64) -> BodyVelocity {
        let left = -self.horizontal.update(eh, t_s);
        let up = self.vertical.update(ev, t_s);
        self.limits.clamp(BodyVelocity { forward_mps: self.forward_mps, left_mps: left, up_mps: up })
    }

    pub fn reset(&mut self) {
        self.horizontal.reset();
        self.vertical.reset();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIMITS: Limits = Limits { forward_mps: 2.5, lateral_mps: 2.5, vertical_mps: 4.0 };

    fn authors() -> InPlumePid {
        InPlumePid { horizontal: Axis::new(3.0, 0.0, 0.0, 1.0), vertical: Axis::new(5.0, 0.0, 0.0, 1.0), forward_mps: 1.0, limits: LIMITS }
    }

    #[test]
    fn the_authors_law_steers_toward_the_centroid() {
        let mut pid = authors();
        // Smoke right of centre and above it: go right (negative left) and up.
        let v = pid.command(0.2, 0.1, 0.0);
        assert!((v.left_mps + 0.6).abs() < 1e-12, "{v:?}");
        assert!((v.up_mps - 0.5).abs() < 1e-12, "{v:?}");
        assert_eq!(v.forward_mps, 1.0);
        // Left of centre and below: go left and down.
        let v = pid.command(-0.1, -0.3, 0.05);
        assert!((v.left_mps - 0.3).abs() < 1e-12 && (v.up_mps + 1.5).abs() < 1e-12, "{v:?}");
        assert_eq!(pid.command(0.0, 0.0, 0.1), BodyVelocity { forward_mps: 1.0, left_mps: 0.0, up_mps: 0.0 });
    }

    #[test]
    fn commands_are_clamped_to_the_limits() {
        let mut pid = authors();
        pid.horizontal.kp = 30.0;
        pid.vertical.kp = 50.0;
        pid.forward_mps = 9.0;
        let v = pid.command(0.5, -0.5, 0.0);
        assert_eq!(v, BodyVelocity { forward_mps: 2.5, left_mps: -2.5, up_mps: -4.0 });
    }

    #[test]
    fn integral_is_clamped_and_derivative_uses_measurement_time() {
        let mut a = Axis::new(0.0, 1.0, 0.0, 0.5);
        a.update(1.0, 0.0);
        assert!((a.update(1.0, 0.25) - 0.25).abs() < 1e-12);
        assert!((a.update(1.0, 10.0) - 0.5).abs() < 1e-12, "integral clamped");
        let mut d = Axis::new(0.0, 0.0, 2.0, 1.0);
        assert_eq!(d.update(0.0, 1.0), 0.0, "no derivative from one sample");
        assert!((d.update(0.1, 1.1) - 2.0).abs() < 1e-9);
        assert_eq!(d.update(0.3, 1.1), 0.0, "a repeat at the same time has no derivative");
        d.reset();
        assert_eq!(d.update(0.5, 2.0), 0.0);
    }
}
