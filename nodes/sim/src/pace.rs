//! [`Pacer`]: keeps simulated time in step with wall time at a real-time factor. After a stall
//! it catches up step by step, but never by more than [`MAX_LAG_S`]: beyond that it resumes from
//! "now" instead of running a burst of steps. The clocks are passed in; nothing here reads time.

/// How far the simulation may fall behind real time before it stops trying to catch up, s.
pub const MAX_LAG_S: f64 = 0.5;

/// What to do at a moment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Due {
    /// Run a step now.
    Step,
    /// The next step is not due yet.
    Wait,
    /// Behind by this many seconds of wall time, more than [`MAX_LAG_S`]: the schedule restarted
    /// from now (and a step is due).
    Resync(f64),
}

/// Pacing state: the wall and sim times of the last (re)start and the factor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pacer {
    /// Simulated seconds per wall second; 0 runs as fast as possible.
    rtf: f64,
    wall0_ns: i64,
    sim0_s: f64,
}

impl Pacer {
    pub fn new(rtf: f64, wall_ns: i64, sim_s: f64) -> Pacer {
        Pacer { rtf, wall0_ns: wall_ns, sim0_s: sim_s }
    }

    pub fn rtf(&self) -> f64 {
        self.rtf
    }

    /// Restarts the schedule from (`wall_ns`, `sim_s`), at a new factor.
    pub fn restart(&mut self, rtf: f64, wall_ns: i64, sim_s: f64) {
        *self = Pacer::new(rtf, wall_ns, sim_s);
    }

    /// Whether the step that starts at `sim_s` is due at `wall_ns`.
    pub fn due(&mut self, wall_ns: i64, sim_s: f64) -> Due {
        if self.rtf <= 0.0 {
            return Due::Step;
        }
        let due_s = (sim_s - self.sim0_s) / self.rtf;
        let elapsed_s = (wall_ns - self.wall0_ns) as f64 * 1e-9;
        if due_s > elapsed_s {
            Due::Wait
        } else if elapsed_s - due_s > MAX_LAG_S {
            self.restart(self.rtf, wall_ns, sim_s);
            Due::Resync(elapsed_s - due_s)
        } else {
            Due::Step
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: i64 = 1_000_000;

    #[test]
    fn real_time_steps_wait_for_the_wall_clock() {
        let mut p = Pacer::new(1.0, 0, 0.0);
        assert_eq!(p.due(0, 0.0), Due::Step);
        assert_eq!(p.due(5 * MS, 0.01), Due::Wait);
        assert_eq!(p.due(10 * MS, 0.01), Due::Step);
        // Twice real time: the step at 0.02 s of sim is due after 10 ms.
        p.restart(2.0, 100 * MS, 0.0);
        assert_eq!(p.due(109 * MS, 0.02), Due::Wait);
        assert_eq!(p.due(110 * MS, 0.02), Due::Step);
    }

    #[test]
    fn a_short_stall_is_caught_up_and_a_long_one_resynchronised() {
        let mut p = Pacer::new(1.0, 0, 0.0);
        // 305 ms late: every step up to now (0, 0.01, ..., 0.30 s) is due, one after another.
        let mut steps = 0;
        while p.due(305 * MS, steps as f64 * 0.01) == Due::Step {
            steps += 1;
        }
        assert_eq!(steps, 31);
        let sim = steps as f64 * 0.01;
        // 2 s of stall: restart from now instead of 200 steps in a burst.
        assert!(matches!(p.due(2_310 * MS, sim), Due::Resync(l) if (l - 2.0).abs() < 1e-6));
        assert_eq!(p.due(2_310 * MS, sim + 0.01), Due::Wait);
    }

    #[test]
    fn factor_zero_always_steps() {
        let mut p = Pacer::new(0.0, 0, 0.0);
        assert_eq!(p.due(0, 1e6), Due::Step);
    }
}
