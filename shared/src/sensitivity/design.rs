//! The Saltelli design of one phase set (docs/statistics.md §2), regenerated row by row.
//!
//! Base row `j` of phase set `r` is point `j` of a `2D`-dimensional sequence: A takes the first
//! `D` coordinates, B the next `D` (speed first in each). For each group `g`, `AB_g` is A with
//! every column of `g` taken from B, and `BA_g` is B with those columns taken from A. Nothing
//! but `(seed, phase set, row)` enters a row, so a batch is rebuilt from its description alone.

use super::counter_rng::{CounterRng, Purpose};
use super::estimators::RowLayout;
use super::models::Law;
use super::sobol_sequence::ScrambledSobol;
use std::f64::consts::PI;

/// How base rows are drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize, Default)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case")]
pub enum SamplerKind {
    /// Scrambled Sobol' points (linear matrix scramble + digital shift per phase set).
    #[default]
    Sobol,
    /// Independent pseudo-random points from a counter-based generator.
    Random,
}

/// A named group of inputs whose indices are estimated together.
#[derive(Debug, Clone, PartialEq)]
pub struct Group {
    /// Name reported in results (`speed`, a band's name, `rest`, `phases`, `x1`).
    pub name: String,
    /// Indices of its inputs, ascending.
    pub members: Vec<usize>,
}

/// The design of a study: inputs, groups, sampler and seed; the same for every phase set.
#[derive(Debug, Clone)]
pub struct Design {
    laws: Vec<Law>,
    group_of: Vec<usize>,
    layout: RowLayout,
    sampler: SamplerKind,
    seed: u64,
    fixed_phases: usize,
}

/// The run of a base row a value belongs to, for messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Run {
    /// Matrix A.
    A,
    /// A with group `g` from B.
    Ab(usize),
    /// B with group `g` from A.
    Ba(usize),
    /// Matrix B.
    B,
}

impl Design {
    /// A design over inputs of laws `laws`, partitioned by `groups` (every input in exactly one
    /// group; the caller guarantees it), with `fixed_phases` phases per phase set.
    pub fn new(
        laws: Vec<Law>,
        groups: &[Group],
        second_order: bool,
        sampler: SamplerKind,
        seed: u64,
        fixed_phases: usize,
    ) -> Self {
        let mut group_of = vec![usize::MAX; laws.len()];
        for (g, group) in groups.iter().enumerate() {
            for &i in &group.members {
                group_of[i] = g;
            }
        }
        debug_assert!(group_of.iter().all(|&g| g != usize::MAX));
        Self {
            laws,
            group_of,
            layout: RowLayout {
                groups: groups.len(),
                second_order,
            },
            sampler,
            seed,
            fixed_phases,
        }
    }

    /// Where each run sits in a row.
    pub fn layout(&self) -> RowLayout {
        self.layout
    }

    /// Number of inputs `D`.
    pub fn inputs(&self) -> usize {
        self.laws.len()
    }

    /// Dimension of the sequence the sampler draws from, `2D`.
    pub(crate) fn sequence_dims(&self) -> usize {
        2 * self.laws.len()
    }

    /// The run at position `t` of a row.
    pub fn run(&self, t: usize) -> Run {
        let l = self.layout;
        if t == l.a() {
            Run::A
        } else if t == l.b() {
            Run::B
        } else if t <= l.groups {
            Run::Ab(t - 1)
        } else {
            Run::Ba(t - 1 - l.groups)
        }
    }

    /// The design of phase set `phase_set`: its sampler state and its fixed phases.
    pub fn phase_set(&self, phase_set: u32) -> PhaseSetDesign<'_> {
        let sobol = match self.sampler {
            SamplerKind::Sobol => Some(ScrambledSobol::new(
                self.sequence_dims(),
                self.seed,
                phase_set,
            )),
            SamplerKind::Random => None,
        };
        let mut rng = CounterRng::new(self.seed, Purpose::Phases, phase_set, 0);
        let phases = (0..self.fixed_phases)
            .map(|_| 2.0 * PI * rng.next_open01())
            .collect();
        PhaseSetDesign {
            design: self,
            phase_set,
            sobol,
            phases,
        }
    }
}

/// One phase set's design, ready to produce rows.
#[derive(Debug)]
pub struct PhaseSetDesign<'a> {
    design: &'a Design,
    phase_set: u32,
    sobol: Option<ScrambledSobol>,
    phases: Vec<f64>,
}

impl PhaseSetDesign<'_> {
    /// The phase set's fixed phases `Phi_k` (rad), uniform on [0, 2 pi).
    pub fn phases(&self) -> &[f64] {
        &self.phases
    }

    /// The uniforms of base row `row`: `a` and `b` (length `D` each) in (0, 1).
    pub fn base_row(&self, row: u32, a: &mut [f64], b: &mut [f64]) {
        let d = self.design.inputs();
        match &self.sobol {
            Some(seq) => {
                let mut point = vec![0.0; 2 * d];
                seq.point(row, &mut point);
                a.copy_from_slice(&point[..d]);
                b.copy_from_slice(&point[d..]);
            }
            None => {
                let mut rng = CounterRng::new(
                    self.design.seed,
                    Purpose::Sample,
                    self.phase_set,
                    u64::from(row),
                );
                a.iter_mut()
                    .chain(b.iter_mut())
                    .for_each(|u| *u = rng.next_open01());
            }
        }
    }

    /// The model inputs of run `t` of the row whose uniforms are `a`, `b`, written to `x`.
    pub(crate) fn run_inputs(&self, t: usize, a: &[f64], b: &[f64], x: &mut [f64]) {
        self.mix(t, a, b, x);
        self.to_inputs(x);
    }

    /// Maps uniforms to model inputs in place through each input's law. Mapping A and B once per
    /// row and then mixing them ([`Self::mix`]) gives the same numbers as `Self::run_inputs`
    /// with one transform per row instead of one per run.
    pub fn to_inputs(&self, u: &mut [f64]) {
        for (xi, law) in u.iter_mut().zip(&self.design.laws) {
            *xi = law.from_unit(*xi);
        }
    }

    /// Row `a` with the columns run `t` takes from `b` (uniforms or inputs alike), into `u`.
    pub fn mix(&self, t: usize, a: &[f64], b: &[f64], u: &mut [f64]) {
        let d = self.design;
        let run = d.run(t);
        for (i, ui) in u.iter_mut().enumerate() {
            let from_b = match run {
                Run::A => false,
                Run::B => true,
                Run::Ab(g) => d.group_of[i] == g,
                Run::Ba(g) => d.group_of[i] != g,
            };
            *ui = if from_b { b[i] } else { a[i] };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn design(second_order: bool, sampler: SamplerKind) -> Design {
        // Inputs: 0 = speed-like uniform, 1..=4 Rayleigh; groups {0}, {1, 2}, {3, 4}.
        let mut laws = vec![Law::Uniform {
            min: 10.0,
            max: 36.0,
        }];
        laws.extend([Law::Rayleigh; 4]);
        let groups = [
            Group {
                name: "speed".into(),
                members: vec![0],
            },
            Group {
                name: "low".into(),
                members: vec![1, 2],
            },
            Group {
                name: "high".into(),
                members: vec![3, 4],
            },
        ];
        Design::new(laws, &groups, second_order, sampler, 5, 4)
    }

    #[test]
    fn mixed_runs_take_exactly_their_groups_columns_from_the_other_matrix() {
        for sampler in [SamplerKind::Sobol, SamplerKind::Random] {
            let d = design(true, sampler);
            let ps = d.phase_set(2);
            let (mut a, mut b) = (vec![0.0; 5], vec![0.0; 5]);
            ps.base_row(17, &mut a, &mut b);
            let runs: Vec<Vec<f64>> = (0..d.layout().runs_per_row())
                .map(|t| {
                    let mut x = vec![0.0; 5];
                    ps.run_inputs(t, &a, &b, &mut x);
                    x
                })
                .collect();
            let (xa, xb) = (&runs[0], &runs[7]);
            assert!(xa.iter().zip(xb).all(|(p, q)| p != q));
            // AB_low (run 2) = A except columns 1, 2 from B; BA_low (run 5) the reverse.
            assert_eq!(runs[2], vec![xa[0], xb[1], xb[2], xa[3], xa[4]]);
            assert_eq!(runs[5], vec![xb[0], xa[1], xa[2], xb[3], xb[4]]);
            // Amplitude inputs do not depend on the speed: AB_speed changes only the speed
            // column, so the Rayleigh variates of A and AB_speed are the same numbers (the model
            // scales them by beta_k(v) itself).
            assert_eq!(runs[1][1..], xa[1..]);
            assert_ne!(runs[1][0], xa[0]);
            assert!(xa[0] >= 10.0 && xa[0] <= 36.0);
        }
    }

    #[test]
    fn rows_and_phases_depend_only_on_seed_phase_set_and_row() {
        let d = design(false, SamplerKind::Sobol);
        let (mut a1, mut b1, mut a2, mut b2) =
            (vec![0.0; 5], vec![0.0; 5], vec![0.0; 5], vec![0.0; 5]);
        d.phase_set(1).base_row(9, &mut a1, &mut b1);
        let other = design(false, SamplerKind::Sobol);
        let ps = other.phase_set(1);
        ps.base_row(8, &mut a2, &mut b2);
        ps.base_row(9, &mut a2, &mut b2);
        assert_eq!((a1.clone(), b1.clone()), (a2.clone(), b2.clone()));
        assert_eq!(d.phase_set(1).phases(), ps.phases());
        assert_ne!(d.phase_set(0).phases(), ps.phases());
        assert!(ps.phases().iter().all(|p| (0.0..2.0 * PI).contains(p)));
    }
}
