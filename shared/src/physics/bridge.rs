//! The modal bridge the time loop runs on (docs/physics.md §1): a simply supported
//! Euler–Bernoulli beam with sine modes in closed form, or a finite-element beam over one or
//! more spans whose modes are tabulated per element (§1.1, [`super::beam`]). Both give the loop
//! the same things: frequencies, damping, the modal force factor, the output factors at the
//! section, the shapes under the axles, and the static correction of the truncated modes.
//!
//! The simply supported span:
//! Mode j has shape `sin(j pi x / L)`, circular frequency `(j pi / L)^2 sqrt(EI / mu)` and modal
//! mass `mu L / 2`. Displacements are positive upward; a downward axle load `P` at `x` drives
//! mode j with `-(2 / (mu L)) P sin(j pi x / L)` per unit modal mass.

use super::beam::{BeamModel, ModeTable, NodalResidual};
use crate::scenario::BridgeSpec;
use std::f64::consts::PI;

/// A prepared bridge: its modes and the mid-span output factors.
#[derive(Debug, Clone)]
pub struct Bridge {
    /// Span `L` (m).
    pub span: f64,
    /// Circular frequency of each mode (rad/s).
    pub omega: Vec<f64>,
    /// Damping ratio of each mode (-).
    pub zeta: Vec<f64>,
    /// Modal force factor `2 / (mu L)` (1/kg): generalised force per unit modal mass of a unit
    /// load at an antinode.
    pub force_factor: f64,
    /// Mode shapes at mid-span `sin(j pi / 2)` (-).
    pub phi_mid: Vec<f64>,
    /// Bottom-fibre strain at mid-span per unit modal coordinate, `-c (j pi / L)^2 phi_j(L/2)`
    /// (1/m): positive in tension under sagging.
    pub strain_mid: Vec<f64>,
    /// The static correction of the mid-span outputs, when the scenario asks for it.
    pub residual: Option<StaticResidual>,
    /// Where the mode shapes come from.
    pub shapes: Shapes,
    /// A beam bridge's output sections (docs/physics.md §5.2); none for the simple span, whose
    /// one section is the mid-span above.
    pub sections: Vec<Section>,
}

/// An output section of a beam bridge prepared for the time loop (docs/physics.md §5.2): its
/// output factors per unit modal coordinate and its static correction.
#[derive(Debug, Clone)]
pub struct Section {
    /// Its name in output names.
    pub name: String,
    /// Position (m from the left abutment).
    pub x: f64,
    /// Whether a support holds its deflection (deflection and acceleration are then zero).
    pub held: bool,
    /// Deflection per unit modal coordinate, per mode (m, upward).
    pub phi: Vec<f64>,
    /// Bottom-fibre strain per unit modal coordinate, per mode (1/m, tension positive).
    pub strain: Vec<f64>,
    /// The static correction of its deflection and strain, when the scenario asks for it.
    pub residual: Option<NodalResidual>,
}

/// The mode shapes of a bridge: in closed form, or tabulated per finite element.
#[derive(Debug, Clone)]
pub enum Shapes {
    /// `sin(j pi x / L)`, which the time loop forms from a rotating phasor.
    Sine,
    /// A finite-element beam's mass-normalised modes (docs/physics.md §1.1).
    Beam(Box<ModeTable>),
}

/// The static correction of a bridge's section (docs/physics.md §5).
#[derive(Debug, Clone, PartialEq)]
pub enum StaticResidual {
    /// The simply supported span's, from the closed-form influence lines.
    Table(ResidualTable),
    /// A finite-element beam's, exact in the element model.
    Beam(Box<NodalResidual>),
}

impl StaticResidual {
    /// Residual deflection at the section (m/N, positive downward) and strain (1/N) per newton
    /// of downward load at `x` (m from the left support; zero off the deck).
    #[inline(always)]
    pub fn at(&self, x: f64) -> (f64, f64) {
        match self {
            StaticResidual::Table(t) => t.at(x),
            StaticResidual::Beam(b) => b.at(x),
        }
    }
}

/// The quasi-static mid-span response that the truncated modes miss (the mode-acceleration
/// method, docs/physics.md §5): per newton of downward load at `x`, the closed-form influence
/// line of the Euler–Bernoulli beam minus the truncated modal sum, tabulated on a uniform grid
/// over the span (with a node at mid-span, where the strain's influence line has its kink) and
/// interpolated linearly, so that a step pays a table lookup per axle instead of a sine per mode.
///
/// Interpolation error: the residual's second derivative is at most `n c / (L EI)` for the
/// strain, so linear interpolation on `G` intervals errs by at most `n / (2 G^2)` of the
/// mid-span static strain (1.5e-7 for 5 modes, 6e-6 for 200).
#[derive(Debug, Clone, PartialEq)]
pub struct ResidualTable {
    /// Grid spacing (m).
    step: f64,
    /// Per node: residual mid-span deflection per newton (m/N, positive downward) and
    /// bottom-fibre strain per newton (1/N), side by side so that a lookup reads one place.
    table: Vec<[f64; 2]>,
}

/// Intervals of the residual's grid (even, so that mid-span is a node).
const RESIDUAL_INTERVALS: usize = 4096;

impl ResidualTable {
    fn new(bridge: &Bridge, flexural_rigidity: f64, fibre: f64) -> Self {
        let l = bridge.span;
        let step = l / RESIDUAL_INTERVALS as f64;
        let table = (0..=RESIDUAL_INTERVALS)
            .map(|g| {
                let x = g as f64 * step;
                let (u, e) = bridge.truncated_midspan(&[x], &[1.0]);
                let (exact_u, exact_e) = exact_midspan(l, flexural_rigidity, fibre, x);
                [exact_u + u, exact_e - e]
            })
            .collect();
        Self { step, table }
    }

    /// Residual mid-span deflection (m/N, positive downward) and strain (1/N) per newton of
    /// downward load at `x` (m from the left support; zero off the deck).
    #[inline]
    pub fn at(&self, x: f64) -> (f64, f64) {
        let s = x / self.step;
        if !(0.0..=RESIDUAL_INTERVALS as f64).contains(&s) {
            return (0.0, 0.0);
        }
        let g = (s as usize).min(RESIDUAL_INTERVALS - 1);
        let f = s - g as f64;
        let [a, b] = *self.table[g..]
            .first_chunk::<2>()
            .expect("g < RESIDUAL_INTERVALS");
        let lerp = |k: usize| a[k] + f * (b[k] - a[k]);
        (lerp(0), lerp(1))
    }
}

/// Closed-form quasi-static mid-span deflection (m, positive downward) and bottom-fibre strain
/// (-) of a simply supported beam of span `l` (m) and stiffness `ei` (N m²) under a unit
/// downward load at `x` (m), with `fibre` the extreme-fibre distance (m): with `a = min(x, L-x)`,
/// `a (3 L^2 - 4 a^2) / (48 EI)` and `c a / (2 EI)` (the mid-span moment `a / 2`).
pub fn exact_midspan(l: f64, ei: f64, fibre: f64, x: f64) -> (f64, f64) {
    if !(0.0..=l).contains(&x) {
        return (0.0, 0.0);
    }
    let a = x.min(l - x);
    (
        a * (3.0 * l * l - 4.0 * a * a) / (48.0 * ei),
        fibre * a / (2.0 * ei),
    )
}

impl Bridge {
    /// The bridge of a parsed scenario.
    pub fn new(spec: &BridgeSpec) -> Self {
        if spec.beam().is_some() {
            return Self::beam(spec);
        }
        let n = spec.modes();
        let l = spec.span();
        let c = (spec.flexural_rigidity() / spec.mass_per_length()).sqrt();
        let wave = |j: usize| (j as f64 + 1.0) * PI / l;
        let mut bridge = Self {
            span: l,
            omega: (0..n).map(|j| wave(j).powi(2) * c).collect(),
            zeta: spec.damping_ratios().to_vec(),
            force_factor: 2.0 / (spec.mass_per_length() * l),
            phi_mid: (0..n).map(mid_shape).collect(),
            strain_mid: (0..n)
                .map(|j| -spec.extreme_fibre_distance() * wave(j).powi(2) * mid_shape(j))
                .collect(),
            residual: None,
            shapes: Shapes::Sine,
            sections: Vec::new(),
        };
        if spec.static_correction() {
            bridge.residual = Some(StaticResidual::Table(ResidualTable::new(
                &bridge,
                spec.flexural_rigidity(),
                spec.extreme_fibre_distance(),
            )));
        }
        bridge
    }

    /// A finite-element beam bridge (docs/physics.md §1.1), its outputs at the first span's
    /// mid-span; mass-normalised modes, so the modal force factor is 1.
    fn beam(spec: &BridgeSpec) -> Self {
        let model = Self::beam_model(spec);
        let fibre = spec.extreme_fibre_distance();
        let node = model.mesh.mid_node(0);
        let (phi_mid, strain_mid) = model.section(node, fibre);
        let residual = spec.static_correction().then(|| {
            StaticResidual::Beam(Box::new(model.residual(node, fibre, &phi_mid, &strain_mid)))
        });
        let beam = spec.beam().expect("a beam bridge");
        let sections = beam
            .sections()
            .iter()
            .map(|s| {
                let (phi, strain) = model.section(s.node, fibre);
                let residual = spec
                    .static_correction()
                    .then(|| model.residual(s.node, fibre, &phi, &strain));
                Section {
                    name: s.name.clone(),
                    x: s.x,
                    held: s.held,
                    phi,
                    strain,
                    residual,
                }
            })
            .collect();
        Self {
            span: model.mesh.length(),
            omega: model.modes.iter().map(|m| m.omega).collect(),
            zeta: spec.damping_ratios().to_vec(),
            force_factor: 1.0,
            phi_mid,
            strain_mid,
            residual,
            shapes: Shapes::Beam(Box::new(model.table)),
            sections,
        }
    }

    /// The finite-element model of a beam bridge's spec.
    pub(crate) fn beam_model(spec: &BridgeSpec) -> BeamModel {
        let beam = spec.beam().expect("a beam bridge");
        // The scenario's bounds (positive sections, at least two supports, no more modes than
        // free deflections) make both matrices positive definite.
        BeamModel::new(beam, spec.modes()).expect("positive definite beam matrices")
    }

    /// Number of modes.
    pub fn modes(&self) -> usize {
        self.omega.len()
    }

    /// Natural frequencies (Hz).
    pub fn frequencies_hz(&self) -> Vec<f64> {
        self.omega.iter().map(|w| w / (2.0 * PI)).collect()
    }

    /// Quasi-static mid-span deflection (m, positive upward) and bottom-fibre strain (-) under
    /// downward `loads` (N) at `positions` (m), as the dynamic model computes it: the modal sum,
    /// plus the static residual when the bridge has one.
    pub fn static_midspan(&self, positions: &[f64], loads: &[f64]) -> (f64, f64) {
        let (mut u, mut e) = self.truncated_midspan(positions, loads);
        if let Some(r) = &self.residual {
            for (x, p) in positions.iter().zip(loads) {
                let (du, de) = r.at(*x);
                u -= p * du;
                e += p * de;
            }
        }
        (u, e)
    }

    /// Quasi-static mid-span deflection (m, positive upward) and strain (-) of the modes alone.
    fn truncated_midspan(&self, positions: &[f64], loads: &[f64]) -> (f64, f64) {
        if let Shapes::Beam(table) = &self.shapes {
            return self.truncated_beam(table, (&self.phi_mid, &self.strain_mid), positions, loads);
        }
        let mut u = 0.0;
        let mut e = 0.0;
        for (j, w) in self.omega.iter().enumerate() {
            let k = (j as f64 + 1.0) * PI / self.span;
            let f: f64 = positions
                .iter()
                .zip(loads)
                .filter(|(x, _)| (0.0..=self.span).contains(*x))
                .map(|(x, p)| p * (k * x).sin())
                .sum();
            let q = -self.force_factor * f / (w * w);
            u += q * self.phi_mid[j];
            e += q * self.strain_mid[j];
        }
        (u, e)
    }

    /// Quasi-static deflection (m, positive upward) and strain (-) of a beam's modes alone at
    /// the section of output factors `(phi, strain)`, under downward `loads` (N) at `positions`.
    fn truncated_beam(
        &self,
        table: &ModeTable,
        (phi, strain): (&[f64], &[f64]),
        positions: &[f64],
        loads: &[f64],
    ) -> (f64, f64) {
        let mut f = vec![0.0; self.modes()];
        for (x, p) in positions.iter().zip(loads) {
            table.at(*x, self.modes(), |j, phi, _| f[j] += p * phi);
        }
        let (mut u, mut e) = (0.0, 0.0);
        for (j, w) in self.omega.iter().enumerate() {
            let q = -self.force_factor * f[j] / (w * w);
            u += q * phi[j];
            e += q * strain[j];
        }
        (u, e)
    }

    /// Quasi-static deflection (m, positive downward) and strain (-) at a beam's `section`
    /// under downward `loads` (N) at `positions` (m): the modal sum plus the section's static
    /// residual when it has one (docs/physics.md §5.2).
    pub fn static_section(
        &self,
        section: &Section,
        positions: &[f64],
        loads: &[f64],
    ) -> (f64, f64) {
        let Shapes::Beam(table) = &self.shapes else {
            return (0.0, 0.0);
        };
        let (u, mut e) =
            self.truncated_beam(table, (&section.phi, &section.strain), positions, loads);
        let mut u = -u;
        if let Some(r) = &section.residual {
            for (x, p) in positions.iter().zip(loads) {
                let (du, de) = r.at(*x);
                u += p * du;
                e += p * de;
            }
        }
        (u, e)
    }

    /// The governing static extremes at `section` over every position of the vehicle (axle
    /// `offsets` behind the front one, m, static `loads`, N): the DIF denominators of §5.2.
    pub fn section_extremes(
        &self,
        section: &Section,
        offsets: &[f64],
        loads: &[f64],
    ) -> SectionExtremes {
        let scan = |which: usize, sign: f64| {
            self.largest(offsets, |positions| {
                let (u, e) = self.static_section(section, positions, loads);
                sign * if which == 0 { u } else { e }
            })
        };
        let governing = |which: usize| {
            let (down, up) = (scan(which, 1.0), scan(which, -1.0));
            if down >= up {
                down
            } else {
                -up
            }
        };
        SectionExtremes {
            deflection: (!section.held).then(|| governing(0)),
            strain: governing(1),
        }
    }

    /// Maxima over every position of the vehicle of the quasi-static mid-span deflection (m,
    /// positive downward) and strain (-): the denominators of the DIFs. Scans the front axle over
    /// the crossing on a fine grid and refines the best point by golden-section search.
    pub fn static_maxima(&self, offsets: &[f64], loads: &[f64]) -> (f64, f64) {
        let u = self.largest(offsets, |positions| {
            -self.static_midspan(positions, loads).0
        });
        let e = self.largest(offsets, |positions| self.static_midspan(positions, loads).1);
        (u, e)
    }

    /// The largest value of `value(positions)` over every position of a vehicle with axle
    /// `offsets` (m) behind its front one: the front axle scanned over the crossing on 4 000
    /// points, the best refined by golden-section search on one grid cell either side.
    fn largest(&self, offsets: &[f64], mut value: impl FnMut(&[f64]) -> f64) -> f64 {
        let length = offsets.iter().cloned().fold(0.0, f64::max);
        let travel = self.span + length;
        let mut positions = vec![0.0; offsets.len()];
        let mut eval = |front: f64| {
            for (p, o) in positions.iter_mut().zip(offsets) {
                *p = front - o;
            }
            value(&positions)
        };
        let grid = 4000;
        let h = travel / grid as f64;
        let (mut arg, mut max) = (0.0, f64::NEG_INFINITY);
        for i in 0..=grid {
            let x = i as f64 * h;
            let v = eval(x);
            if v > max {
                (arg, max) = (x, v);
            }
        }
        // Golden-section search on [arg - h, arg + h].
        let g = (5f64.sqrt() - 1.0) / 2.0;
        let (mut a, mut b) = (arg - h, arg + h);
        for _ in 0..60 {
            let c = b - g * (b - a);
            let d = a + g * (b - a);
            if eval(c) > eval(d) {
                b = d;
            } else {
                a = c;
            }
        }
        max.max(eval(0.5 * (a + b)))
    }
}

/// The governing static response of a section over every position of the vehicle
/// (docs/physics.md §5.2): of its largest downward and largest upward value the larger in
/// magnitude, signed (a hogging strain is negative).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SectionExtremes {
    /// Deflection (m, positive downward); `None` where a support holds the section.
    pub deflection: Option<f64>,
    /// Bottom-fibre strain (-, tension positive).
    pub strain: f64,
}

/// `sin(j pi / 2)` for 0-based mode index j, exactly 0 or ±1.
fn mid_shape(j: usize) -> f64 {
    match j % 4 {
        0 => 1.0,
        2 => -1.0,
        _ => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pirton_lane_matches_table_one() {
        let b = Bridge::new(&BridgeSpec::default());
        // Paper Table I: 20, 80, 180 rad/s; docs/physics.md §1: 20.0, 80.0, 179.9 and f_1 = 3.18 Hz.
        for (w, table) in b.omega.iter().zip([20.0, 80.0, 180.0]) {
            assert!((w - table).abs() / table < 0.002, "{w} vs {table}");
        }
        assert!((b.frequencies_hz()[0] - 3.18).abs() < 0.005);
        assert_eq!(b.modes(), 10);
    }

    #[test]
    fn static_correction_restores_the_beam_formulas_at_every_position() {
        // With the residual, the 10-mode static response is the closed-form influence line
        // (within the table's interpolation error, n / (2 G^2) of the mid-span value); without
        // it, the strain under a mid-span load is the truncated series, 7 % short.
        let b = Bridge::new(&BridgeSpec::default());
        assert!(b.residual.is_some());
        let (l, ei) = (40.0, 1.26e11);
        let (_, mid_strain) = exact_midspan(l, ei, 1.0, 20.0);
        for x in [0.0, 0.37, 5.0, 13.3, 19.99, 20.0, 27.123, 39.9, 40.0] {
            let (u, e) = b.static_midspan(&[x], &[1.0]);
            let (exact_u, exact_e) = exact_midspan(l, ei, 1.0, x);
            assert!(
                (-u - exact_u).abs() < 1e-6 * l.powi(3) / (48.0 * ei),
                "u at {x}"
            );
            assert!(
                (e - exact_e).abs() < 1e-6 * mid_strain,
                "e at {x}: {e} vs {exact_e}"
            );
        }
        assert_eq!(b.residual.as_ref().unwrap().at(-0.1), (0.0, 0.0));
        assert_eq!(b.residual.as_ref().unwrap().at(40.1), (0.0, 0.0));
        let plain = serde_json::json!({"modes": 5, "static_correction": false});
        let plain = BridgeSpec::from_value(&plain, "");
        let plain = Bridge::new(&plain.unwrap());
        assert!(plain.residual.is_none());
        let (_, e) = plain.static_midspan(&[20.0], &[1.0]);
        // sum over odd j <= 5 of 1/j^2, over pi^2 / 8.
        let truncated = (1.0 + 1.0 / 9.0 + 1.0 / 25.0) / (PI * PI / 8.0);
        assert!((e / mid_strain - truncated).abs() < 1e-12);
    }

    #[test]
    fn static_deflection_converges_to_the_beam_formula() {
        // A point load P at mid-span: u = P L^3 / (48 EI), downward. The modal series sums
        // 1/j^4 over odd j; truncated after n modes its relative error is about 1/(6 n^3) / (pi^4/96)
        // = 1.7e-7 for n = 99.
        let spec = BridgeSpec::from_value(
            &serde_json::json!({"modes": 99, "static_correction": false}),
            "",
        )
        .unwrap();
        let b = Bridge::new(&spec);
        let p = 1e5;
        let (u, _) = b.static_midspan(&[20.0], &[p]);
        let exact = p * 40f64.powi(3) / (48.0 * 1.26e11);
        assert!((-u - exact).abs() / exact < 2.5e-7, "{u} vs {exact}");
        let (max_u, _) = b.static_maxima(&[0.0], &[p]);
        assert!((max_u - exact).abs() / exact < 2.5e-7);
    }
}
