//! Road events (docs/physics.md §3): steps, ramps and cosine bumps added to a road's surface,
//! seen through the tyre's moving-average window in closed form, and sampled onto the run's
//! profile grid.
//!
//! Each event is a function `f(u)` of the distance `u = x - x_e` past its start, with its
//! integral `F(u) = ∫_{-∞}^u f`. The centred moving average of length `a` is exact from them:
//! height `(F(u + a/2) - F(u - a/2)) / a`, slope `(f(u + a/2) - f(u - a/2)) / a`; so a step
//! becomes a ramp of length `a`, as the harmonic road's sinc factor is its exact average
//! (`envelope.rs`). The average is linear, so averaging the sum of a surface and its events
//! equals adding the averaged events to the averaged surface.

use super::profile::SampledProfile;
use crate::scenario::{EventKind, RoadEvent};
use std::f64::consts::PI;

/// Samples per shortest feature of the events (a step's window, a ramp's or bump's length).
const SAMPLES_PER_FEATURE: f64 = 32.0;
/// The finest grid spacing events ask for (m), as a measured profile's finest (`mod.rs`).
const FINEST_SPACING: f64 = 0.005;
/// The coarsest grid spacing of a road with events only (m).
const COARSEST_SPACING: f64 = 0.05;

/// A road's events and the tyre window they are seen through, prepared for many runs.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadEvents {
    events: Vec<RoadEvent>,
    /// The tyre's moving-average window `a` (m; 0: none).
    window: f64,
}

impl RoadEvents {
    /// `events` seen through a window of `window` (m; 0 disables it, which the scenario allows
    /// only without steps).
    pub fn new(events: &[RoadEvent], window: f64) -> Self {
        Self {
            events: events.to_vec(),
            window,
        }
    }

    /// Height (m) and slope (-) of the events together at `x` (m, bridge coordinates), as the
    /// tyre sees them.
    pub fn eval(&self, x: f64) -> (f64, f64) {
        self.events.iter().fold((0.0, 0.0), |(r, dr), e| {
            let (h, s) = enveloped(e, x - e.x(), self.window);
            (r + h, dr + s)
        })
    }

    /// The shortest length over which an event changes the road (m): a step's window, a ramp's
    /// length or the window that rounds its corners, a bump's length.
    fn shortest_feature(&self) -> f64 {
        let a = self.window;
        self.events
            .iter()
            .map(|e| match e.kind() {
                EventKind::Step => a,
                EventKind::Ramp if a > 0.0 => e.length().min(a),
                EventKind::Ramp | EventKind::Bump => e.length(),
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// The highest spatial frequency the events put under a tyre (cycles/m), for the time step
    /// (docs/physics.md §4): one over their shortest feature.
    pub fn n_max(&self) -> f64 {
        1.0 / self.shortest_feature()
    }

    /// The grid spacing (m) that resolves every event: `SAMPLES_PER_FEATURE` samples over the
    /// shortest feature, within `FINEST_SPACING` and `COARSEST_SPACING`.
    pub fn spacing(&self) -> f64 {
        (self.shortest_feature() / SAMPLES_PER_FEATURE).clamp(FINEST_SPACING, COARSEST_SPACING)
    }

    /// `surface` (`None`: level) with the events added, over `[lo, hi]` (m). The surface keeps
    /// its grid when it is fine enough for the events; otherwise each of its cells is split
    /// into equal parts, which its cubic pieces reproduce exactly, so the surface the tyre
    /// meets is unchanged and the events add to it.
    pub fn add_to(&self, surface: Option<&SampledProfile>, lo: f64, hi: f64) -> SampledProfile {
        let h = self.spacing();
        let mut p = match surface {
            Some(s) => s.refined((s.h / h).ceil().max(1.0) as usize),
            None => {
                let n = ((hi - lo) / h).ceil() as usize + 1;
                SampledProfile {
                    x0: lo,
                    h,
                    inv_h: 1.0 / h,
                    height: vec![0.0; n],
                    slope: vec![0.0; n],
                }
            }
        };
        let n = p.height.len();
        for e in &self.events {
            // Only the nodes within the event's reach (and its window) take its shape; those
            // past it take its final level, those before it nothing.
            let (from, to, level) = reach(e, self.window);
            let node = |x: f64| ((x - p.x0) * p.inv_h).clamp(0.0, n as f64);
            let (first, last) = (
                node(from).floor() as usize,
                (node(to).ceil() as usize + 1).min(n),
            );
            for i in first..last {
                let (r, dr) = enveloped(e, p.x0 + i as f64 * p.h - e.x(), self.window);
                p.height[i] += r;
                p.slope[i] += dr;
            }
            if level != 0.0 {
                p.height[last..].iter_mut().for_each(|r| *r += level);
            }
        }
        p
    }
}

/// Where event `e`, seen through a window of `a` (m), changes the road: from (m), to (m), and
/// its level (m) past that.
fn reach(e: &RoadEvent, a: f64) -> (f64, f64, f64) {
    let (end, level) = extent(e);
    (e.x() - 0.5 * a, e.x() + end + 0.5 * a, level)
}

/// Event `e`'s length past its start (m) and the level (m) it leaves the road at.
fn extent(e: &RoadEvent) -> (f64, f64) {
    match e.kind() {
        EventKind::Step => (0.0, e.height()),
        EventKind::Ramp => (e.length(), e.height()),
        EventKind::Bump => (e.length(), 0.0),
    }
}

/// Event `e`'s height (m) and slope (-) at `u` (m) past its start, averaged over a window of
/// `a` (m; 0: as it is).
fn enveloped(e: &RoadEvent, u: f64, a: f64) -> (f64, f64) {
    let (end, level) = extent(e);
    let half = 0.5 * a;
    if u - half > end {
        return (level, 0.0);
    }
    if u + half < 0.0 {
        return (0.0, 0.0);
    }
    if a > 0.0 {
        let (lo, hi) = (u - half, u + half);
        (
            (integral(e, hi) - integral(e, lo)) / a,
            (raw(e, hi).0 - raw(e, lo).0) / a,
        )
    } else {
        raw(e, u)
    }
}

/// Event `e`'s own height (m) and slope (-) at `u` (m) past its start; at a jump (a step's
/// height, a ramp's slope at its ends) the mean of the two sides, so that a node on the corner
/// of an averaged step carries the mean of the slopes beside it.
fn raw(e: &RoadEvent, u: f64) -> (f64, f64) {
    let (h, l) = (e.height(), e.length());
    match e.kind() {
        EventKind::Step if u > 0.0 => (h, 0.0),
        EventKind::Step if u == 0.0 => (0.5 * h, 0.0),
        EventKind::Ramp if u > l => (h, 0.0),
        EventKind::Ramp if u == l => (h, 0.5 * h / l),
        EventKind::Ramp if u > 0.0 => (h * u / l, h / l),
        EventKind::Ramp if u == 0.0 => (0.0, 0.5 * h / l),
        EventKind::Bump if u > 0.0 && u < l => {
            let (s, c) = (2.0 * PI * u / l).sin_cos();
            (0.5 * h * (1.0 - c), PI * h / l * s)
        }
        _ => (0.0, 0.0),
    }
}

/// The integral (m²) of event `e`'s height from far before it to `u` (m) past its start.
fn integral(e: &RoadEvent, u: f64) -> f64 {
    let (h, l) = (e.height(), e.length());
    if u <= 0.0 {
        return 0.0;
    }
    match e.kind() {
        EventKind::Step => h * u,
        EventKind::Ramp if u <= l => 0.5 * h * u * u / l,
        EventKind::Ramp => h * (u - 0.5 * l),
        EventKind::Bump if u < l => 0.5 * h * (u - l / (2.0 * PI) * (2.0 * PI * u / l).sin()),
        EventKind::Bump => 0.5 * h * l,
    }
}
