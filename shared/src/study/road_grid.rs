//! The road's harmonic grid as a study groups it (docs/statistics.md §1.1): a temporal grid of
//! frequencies (Hz) that stay fixed while their wavelengths move with the speed, or a spatial
//! grid of spatial frequencies (cycles/m) that stay fixed while their temporal frequencies move.
//! Bands are matched against the grid in its own unit, and every group of harmonics is described
//! in both units over the study's speeds, with the vehicle's and the bridge's modes inside it.

use super::definition::Band;
use super::mode_speeds::{self, Window};
use super::results::{Coverage, CoverageAtSpeed, ModeInBand};
use crate::physics::eigen::EigenReport;
use crate::physics::HarmonicGrid;

/// Which grid a road has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GridKind {
    /// Temporal frequencies (Hz).
    Temporal,
    /// Spatial frequencies (cycles/m).
    Spatial,
}

/// The harmonics of a road grid: point `x_k` stands for the cell `[x_k, x_k + step)`.
#[derive(Debug, Clone)]
pub struct RoadGrid {
    kind: GridKind,
    /// `x_k`, Hz or cycles/m, computed as the road computes them.
    points: Vec<f64>,
    /// Cell width (Hz or cycles/m).
    step: f64,
}

/// The edges of a band in the unit it was given, `[lo, hi)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Edges {
    /// Temporal frequencies (Hz).
    Hz(f64, f64),
    /// Wavelengths (m).
    Wavelength(f64, f64),
    /// Spatial frequencies (cycles/m).
    CyclesPerM(f64, f64),
}

impl Edges {
    /// The edges a band gives, when it gives exactly one complete pair (the caller reports
    /// anything else against the band's fields).
    pub fn of(band: &Band) -> Option<Self> {
        let pairs = [
            (band.min_hz, band.max_hz),
            (band.min_wavelength_m, band.max_wavelength_m),
            (band.min_cycles_per_m, band.max_cycles_per_m),
        ];
        match pairs {
            [(Some(a), Some(b)), (None, None), (None, None)] => Some(Edges::Hz(a, b)),
            [(None, None), (Some(a), Some(b)), (None, None)] => Some(Edges::Wavelength(a, b)),
            [(None, None), (None, None), (Some(a), Some(b))] => Some(Edges::CyclesPerM(a, b)),
            _ => None,
        }
    }

    /// `(lo, hi)` in the band's own unit.
    pub fn pair(self) -> (f64, f64) {
        match self {
            Edges::Hz(a, b) | Edges::Wavelength(a, b) | Edges::CyclesPerM(a, b) => (a, b),
        }
    }

    /// The unit's name in messages.
    pub fn unit(self) -> &'static str {
        match self {
            Edges::Hz(..) => "Hz",
            Edges::Wavelength(..) => "m",
            Edges::CyclesPerM(..) => "cycles/m",
        }
    }

    /// The grid this unit groups: Hz a temporal grid, wavelengths and cycles/m a spatial one.
    pub fn grid_kind(self) -> GridKind {
        match self {
            Edges::Hz(..) => GridKind::Temporal,
            Edges::Wavelength(..) | Edges::CyclesPerM(..) => GridKind::Spatial,
        }
    }

    /// Whether grid point `x` (in the grid's unit, which matches this band's) lies in the band.
    fn contains(self, x: f64) -> bool {
        match self {
            Edges::Hz(a, b) | Edges::CyclesPerM(a, b) => x >= a && x < b,
            Edges::Wavelength(a, b) => {
                let wavelength = 1.0 / x;
                wavelength >= a && wavelength < b
            }
        }
    }
}

impl RoadGrid {
    /// The simulator's temporal grid, its points `omega_k / 2 pi` exactly as
    /// [`HarmonicGrid::frequency_hz`] gives them.
    pub fn temporal(grid: &HarmonicGrid) -> Self {
        let step = (grid.omega_max - grid.omega_min) / grid.count as f64 / std::f64::consts::TAU;
        Self {
            kind: GridKind::Temporal,
            points: (0..grid.count).map(|k| grid.frequency_hz(k)).collect(),
            step,
        }
    }

    /// A spatial grid of `count` harmonics on `[lo, hi)` (cycles/m), its points
    /// `lo + k (hi - lo) / count` as the road computes them (docs/physics.md §3).
    pub fn spatial(lo: f64, hi: f64, count: usize) -> Self {
        let step = (hi - lo) / count as f64;
        Self {
            kind: GridKind::Spatial,
            points: (0..count).map(|k| lo + k as f64 * step).collect(),
            step,
        }
    }

    /// Temporal or spatial.
    pub fn kind(&self) -> GridKind {
        self.kind
    }

    /// Number of harmonics.
    pub fn count(&self) -> usize {
        self.points.len()
    }

    /// The grid in words, for messages: `710 harmonics from 0.2765 to 12.02 Hz`.
    pub fn describe(&self) -> String {
        let (lo, hi) = (self.points[0], self.points[self.count() - 1]);
        match self.kind {
            GridKind::Temporal => format!("{} harmonics from {lo:.4} to {hi:.4} Hz", self.count()),
            GridKind::Spatial => format!(
                "{} harmonics from {lo:.4} to {hi:.4} cycles/m, wavelengths {:.4} to {:.4} m",
                self.count(),
                1.0 / hi,
                1.0 / lo
            ),
        }
    }

    /// The harmonics (0-based) whose grid point lies in `edges`, of the grid's own kind.
    pub fn members(&self, edges: Edges) -> impl Iterator<Item = usize> + '_ {
        (0..self.count()).filter(move |&k| edges.contains(self.points[k]))
    }

    /// The temporal frequencies `[lo, hi)` (Hz) of cells `a..=b` at speed `v` (m/s).
    fn hz_at(&self, a: usize, b: usize, v: f64) -> (f64, f64) {
        let (lo, hi) = (self.points[a], self.points[b] + self.step);
        match self.kind {
            GridKind::Temporal => (lo, hi),
            GridKind::Spatial => (v * lo, v * hi),
        }
    }

    /// What the group `name` of harmonics `members` (0-based, ascending) covers in both units
    /// at speeds `v_min` and `v_max` (m/s), with the modes of `eigen` inside their cells, and the
    /// speeds of the whole range at which it excites each mode: between the band's `edges`, or
    /// for a group without edges (`rest`) its cells (docs/statistics.md §1.3); `None` without
    /// members.
    pub fn coverage(
        &self,
        name: &str,
        members: &[usize],
        edges: Option<Edges>,
        v_min: f64,
        v_max: f64,
        eigen: &EigenReport,
    ) -> Option<Coverage> {
        let runs = runs(members);
        if runs.is_empty() {
            return None;
        }
        let at = |v: f64| {
            let cells: Vec<(f64, f64)> = runs.iter().map(|&(a, b)| self.hz_at(a, b, v)).collect();
            let min_hz = cells[0].0;
            let max_hz = cells[cells.len() - 1].1;
            let modes = modes_in(&cells, eigen);
            CoverageAtSpeed {
                speed: v,
                min_hz,
                max_hz,
                min_wavelength_m: v / max_hz,
                max_wavelength_m: v / min_hz,
                modes,
            }
        };
        let (slowest, fastest) = (at(v_min), at(v_max));
        let windows: Vec<Window> = match edges {
            Some(e) => vec![window(e)],
            None => runs.iter().map(|&(a, b)| self.window(a, b)).collect(),
        };
        let modes = mode_speeds::mode_speeds(&windows, v_min, v_max, eigen);
        let hz = self.kind == GridKind::Temporal;
        let explanation = mode_speeds::explain(name, &modes, hz, v_min, v_max);
        Some(Coverage {
            harmonics: members.len(),
            min_hz: slowest.min_hz.min(fastest.min_hz),
            max_hz: slowest.max_hz.max(fastest.max_hz),
            min_wavelength_m: slowest.min_wavelength_m.min(fastest.min_wavelength_m),
            max_wavelength_m: slowest.max_wavelength_m.max(fastest.max_wavelength_m),
            slowest,
            fastest,
            mode_speeds: modes,
            explanation: Some(explanation),
        })
    }

    /// What cells `a..=b` cover at every speed: wavelengths (m) on a spatial grid, Hz on a
    /// temporal one.
    fn window(&self, a: usize, b: usize) -> Window {
        let (lo, hi) = (self.points[a], self.points[b] + self.step);
        match self.kind {
            GridKind::Temporal => Window::Hz(lo, hi),
            GridKind::Spatial => Window::Wavelength(1.0 / hi, 1.0 / lo),
        }
    }
}

/// What a band's edges cover at every speed: its wavelengths (m; cycles/m inverted, 0 cycles/m
/// an infinite wavelength), or its temporal frequencies (Hz).
fn window(edges: Edges) -> Window {
    match edges {
        Edges::Hz(a, b) => Window::Hz(a, b),
        Edges::Wavelength(a, b) => Window::Wavelength(a, b),
        Edges::CyclesPerM(a, b) => Window::Wavelength(1.0 / b, 1.0 / a),
    }
}

/// Runs of consecutive indices `(first, last)` in an ascending list.
fn runs(members: &[usize]) -> Vec<(usize, usize)> {
    let mut out: Vec<(usize, usize)> = Vec::new();
    for &k in members {
        match out.last_mut() {
            Some((_, last)) if *last + 1 == k => *last = k,
            _ => out.push((k, k)),
        }
    }
    out
}

/// The vehicle's and the bridge's natural frequencies inside any of `cells` (Hz, `[lo, hi)`).
fn modes_in(cells: &[(f64, f64)], eigen: &EigenReport) -> Vec<ModeInBand> {
    let inside = |f: f64| cells.iter().any(|&(lo, hi)| f >= lo && f < hi);
    let vehicle = eigen
        .vehicle
        .modes
        .iter()
        .enumerate()
        .map(|(i, m)| ModeInBand {
            body: "vehicle".to_string(),
            mode: i + 1,
            frequency_hz: m.frequency_hz,
            dof: Some(m.dominant_dof.clone()),
        });
    let bridge = eigen
        .bridge
        .frequencies_hz
        .iter()
        .enumerate()
        .map(|(i, &f)| ModeInBand {
            body: "bridge".to_string(),
            mode: i + 1,
            frequency_hz: f,
            dof: None,
        });
    vehicle
        .chain(bridge)
        .filter(|m| inside(m.frequency_hz))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_split_at_gaps() {
        assert_eq!(runs(&[0, 1, 2, 5, 6, 9]), vec![(0, 2), (5, 6), (9, 9)]);
        assert!(runs(&[]).is_empty());
    }

    #[test]
    fn spatial_cells_read_as_wavelengths_and_move_in_hz_with_speed() {
        // 0.01 .. 2.01 cycles/m in 200 cells of 0.01: harmonics 9..=18 are n = 0.1 .. 0.19,
        // cells [0.1, 0.2) cycles/m = wavelengths (5, 10] m; at 20 m/s that is [2, 4) Hz.
        let grid = RoadGrid::spatial(0.01, 2.01, 200);
        let band = Edges::Wavelength(5.0 + 1e-9, 10.0 + 1e-9);
        let members: Vec<usize> = grid.members(band).collect();
        assert_eq!(members, (9..=18).collect::<Vec<_>>());
        let eigen = EigenReport {
            vehicle: crate::physics::eigen::VehicleEigen {
                frequencies_hz: vec![],
                modes: vec![],
                note: None,
            },
            traffic: vec![],
            bridge: crate::physics::eigen::BridgeEigen {
                frequencies_hz: vec![2.5, 10.0],
            },
        };
        let c = grid
            .coverage("5-10 m", &members, Some(band), 10.0, 20.0, &eigen)
            .unwrap();
        assert!((c.fastest.min_hz - 2.0).abs() < 1e-12 && (c.fastest.max_hz - 4.0).abs() < 1e-12);
        assert!((c.slowest.min_hz - 1.0).abs() < 1e-12 && (c.slowest.max_hz - 2.0).abs() < 1e-12);
        assert!(
            (c.min_wavelength_m - 5.0).abs() < 1e-9 && (c.max_wavelength_m - 10.0).abs() < 1e-9
        );
        assert_eq!(c.fastest.modes.len(), 1);
        assert_eq!(c.fastest.modes[0].frequency_hz, 2.5);
        assert!(c.slowest.modes.is_empty());
        assert_eq!((c.min_hz, c.harmonics), (c.slowest.min_hz, 10));
        // 2.5 Hz meets [5, 10) m at v in [12.5, 25] m/s, cut at 20; 10 Hz needs 50 m/s.
        assert_eq!(c.mode_speeds.len(), 1);
        let m = &c.mode_speeds[0];
        assert!((m.min_speed - 12.5).abs() < 1e-6 && m.max_speed == 20.0);
        assert_eq!(
            c.explanation.as_deref(),
            Some("5-10 m: bridge mode 1 2.5 Hz from 12.5 to 20 m/s.")
        );
        // Without edges the cells decide: [0.1, 0.2) cycles/m are (5, 10] m.
        let rest = grid
            .coverage("rest", &members, None, 10.0, 20.0, &eigen)
            .unwrap();
        assert!((rest.mode_speeds[0].min_speed - 12.5).abs() < 1e-9);
    }
}
