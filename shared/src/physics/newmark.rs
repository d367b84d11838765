//! Newmark-beta constants, average acceleration (`gamma = 1/2`, `beta = 1/4`): unconditionally
//! stable and without numerical damping (docs/physics.md §4).
//!
//! With `u` the displacement, the step reads `u_{n+1}` from the effective equation
//! `(K + a1 C + a0 M) u_{n+1} = f_{n+1} + M (a0 u_n + a2 u'_n + u''_n) + C (a1 u_n + u'_n)`, then
//! `u''_{n+1} = a0 (u_{n+1} - u_n) - a2 u'_n - u''_n` and
//! `u'_{n+1} = u'_n + dt/2 (u''_n + u''_{n+1})`.

/// The constants of one time step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Newmark {
    /// Time step `dt` (s).
    pub dt: f64,
    /// `4 / dt^2` (1/s²).
    pub a0: f64,
    /// `2 / dt` (1/s).
    pub a1: f64,
    /// `4 / dt` (1/s).
    pub a2: f64,
}

impl Newmark {
    /// Constants for time step `dt` (s).
    pub fn new(dt: f64) -> Self {
        Self {
            dt,
            a0: 4.0 / (dt * dt),
            a1: 2.0 / dt,
            a2: 4.0 / dt,
        }
    }

    /// Acceleration at n+1 from the new displacement and the old state.
    #[inline]
    pub fn acceleration(&self, u_new: f64, u: f64, v: f64, a: f64) -> f64 {
        self.a0 * (u_new - u) - self.a2 * v - a
    }

    /// Velocity at n+1 from the old velocity and both accelerations.
    #[inline]
    pub fn velocity(&self, v: f64, a: f64, a_new: f64) -> f64 {
        v + 0.5 * self.dt * (a + a_new)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_oscillator_keeps_its_amplitude_and_lags_by_the_known_period_error() {
        // Average acceleration: no amplitude decay; period elongation T'/T with
        // omega dt = 2 atan(Omega dt / 2) (Omega = numerical frequency).
        let (w, dt) = (2.0 * std::f64::consts::PI, 0.05);
        let nm = Newmark::new(dt);
        let (mut u, mut v, mut a) = (1.0, 0.0, -w * w);
        let k_hat = w * w + nm.a0;
        let steps = 400;
        let mut max_late: f64 = 0.0;
        for n in 1..=steps {
            let u_new = (nm.a0 * u + nm.a2 * v + a) / k_hat;
            let a_new = nm.acceleration(u_new, u, v, a);
            v = nm.velocity(v, a, a_new);
            (u, a) = (u_new, a_new);
            if n > steps - 40 {
                max_late = max_late.max(u.abs());
            }
        }
        assert!((max_late - 1.0).abs() < 1e-3, "{max_late}");
        let numerical = 2.0 * (w * dt / 2.0).atan() / dt;
        let exact = (numerical * steps as f64 * dt).cos();
        assert!((u - exact).abs() < 1e-9, "{u} vs {exact}");
    }
}
