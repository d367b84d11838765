//! The mesh of a beam bridge and its global matrices (docs/physics.md §1.1): nodes over the
//! spans, elements located by position, supports as constrained DOFs, and the stiffness and
//! consistent mass matrices assembled over the free DOFs from each element's section.

use super::element::{self, ElementMatrix};
use crate::scenario::{BeamSpec, Support};
use nalgebra::{DMatrix, DVector};

/// Nodes and elements of a beam over its spans: `elements_per_span` equal elements per span,
/// two DOFs per node (deflection `w`, m, upward; slope `dw/dx`), node `i` owning DOFs `2i` and
/// `2i + 1`, element `e` joining nodes `e` and `e + 1`.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    /// Position of each span's left end and, last, the right abutment (m).
    span_ends: Vec<f64>,
    /// Elements per span.
    per_span: usize,
    /// Per global DOF: its index among the free DOFs, `None` where a support holds it.
    free: Vec<Option<usize>>,
    /// Number of free DOFs.
    free_count: usize,
}

/// Where a position lies on the mesh: its element, the local coordinate `xi` in [0, 1] and the
/// element's length `h` (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Place {
    /// Element index.
    pub element: usize,
    /// Local coordinate in [0, 1].
    pub xi: f64,
    /// Element length (m).
    pub h: f64,
}

impl Mesh {
    /// The mesh of `beam`: its spans, elements and supports.
    pub fn new(beam: &BeamSpec) -> Self {
        let per_span = beam.elements_per_span();
        let mut span_ends = vec![0.0];
        for s in beam.spans() {
            span_ends.push(span_ends.last().copied().unwrap_or(0.0) + s);
        }
        let nodes = beam.spans().len() * per_span + 1;
        let mut held = vec![false; 2 * nodes];
        for (i, support) in beam.supports().iter().enumerate() {
            let node = i * per_span;
            held[2 * node] = true;
            if *support == Support::Clamped {
                held[2 * node + 1] = true;
            }
        }
        let mut free_count = 0;
        let free = held
            .iter()
            .map(|&h| {
                (!h).then(|| {
                    free_count += 1;
                    free_count - 1
                })
            })
            .collect();
        Self {
            span_ends,
            per_span,
            free,
            free_count,
        }
    }

    /// Number of elements.
    pub fn elements(&self) -> usize {
        (self.span_ends.len() - 1) * self.per_span
    }
    /// Number of free DOFs.
    pub fn free_count(&self) -> usize {
        self.free_count
    }
    /// Length abutment to abutment (m).
    pub fn length(&self) -> f64 {
        self.span_ends.last().copied().unwrap_or(0.0)
    }
    /// The node at the middle of span `s` (`per_span` is even).
    pub fn mid_node(&self, s: usize) -> usize {
        s * self.per_span + self.per_span / 2
    }
    /// The node over support `i` (0 = the left abutment).
    #[cfg(test)]
    pub fn support_node(&self, i: usize) -> usize {
        i * self.per_span
    }
    /// Position of node `i` (m).
    pub fn node_x(&self, i: usize) -> f64 {
        let s = (i / self.per_span).min(self.span_ends.len() - 2);
        let k = i - s * self.per_span;
        let (a, b) = (self.span_ends[s], self.span_ends[s + 1]);
        a + (b - a) * k as f64 / self.per_span as f64
    }
    /// Length of element `e` (m).
    pub fn element_length(&self, e: usize) -> f64 {
        let s = e / self.per_span;
        (self.span_ends[s + 1] - self.span_ends[s]) / self.per_span as f64
    }
    /// The place of `x` (m from the left abutment), `None` off the beam.
    #[inline(always)]
    pub fn locate(&self, x: f64) -> Option<Place> {
        let ends = &self.span_ends;
        if !(0.0..=self.length()).contains(&x) {
            return None;
        }
        let mut s = 0;
        while s + 2 < ends.len() && x >= ends[s + 1] {
            s += 1;
        }
        let h = (ends[s + 1] - ends[s]) / self.per_span as f64;
        let local = (x - ends[s]) / h;
        let k = (local as usize).min(self.per_span - 1);
        Some(Place {
            element: s * self.per_span + k,
            xi: local - k as f64,
            h,
        })
    }
    /// The free index of global DOF `d`.
    pub fn free_index(&self, d: usize) -> Option<usize> {
        self.free[d]
    }
    /// A vector over the free DOFs spread onto every global DOF (zero where held).
    pub fn expand(&self, v: &DVector<f64>) -> Vec<f64> {
        self.free.iter().map(|f| f.map_or(0.0, |i| v[i])).collect()
    }
    /// The element vector `values` (on element `e`'s four DOFs) gathered onto the free DOFs.
    pub fn gather(&self, e: usize, values: [f64; 4]) -> DVector<f64> {
        let mut out = DVector::zeros(self.free_count);
        for (k, v) in values.iter().enumerate() {
            if let Some(i) = self.free[2 * e + k] {
                out[i] += v;
            }
        }
        out
    }
}

/// One element's matrices, and its EI at its two ends (N m²), from which its end moments give
/// the curvature there.
#[derive(Debug, Clone, PartialEq)]
pub struct Element {
    /// Stiffness.
    pub stiffness: ElementMatrix,
    /// Consistent mass.
    pub mass: ElementMatrix,
    /// EI at the left and right ends (N m²).
    pub rigidity: [f64; 2],
}

/// Stiffness `K` and consistent mass `M` over the free DOFs of `beam` on `mesh` (N/m…, kg…),
/// and every element's own: each integrated over the pieces where its section is constant.
pub fn matrices(beam: &BeamSpec, mesh: &Mesh) -> (DMatrix<f64>, DMatrix<f64>, Vec<Element>) {
    let n = mesh.free_count();
    let (mut k, mut m) = (DMatrix::zeros(n, n), DMatrix::zeros(n, n));
    let mut elements = Vec::with_capacity(mesh.elements());
    let breaks = beam.section_breaks();
    for e in 0..mesh.elements() {
        let (a, h) = (mesh.node_x(e), mesh.element_length(e));
        let b = a + h;
        let mut cuts = vec![0.0];
        cuts.extend(
            breaks
                .iter()
                .filter(|&&x| a < x && x < b)
                .map(|x| (x - a) / h),
        );
        cuts.push(1.0);
        let pieces: Vec<(f64, f64, f64, f64)> = cuts
            .windows(2)
            .map(|w| {
                let (ei, mu) = beam.section_at(a + 0.5 * (w[0] + w[1]) * h);
                (w[0], w[1], ei, mu)
            })
            .collect();
        let (ke, me) = element::matrices(h, &pieces);
        add(&mut k, mesh, e, &ke);
        add(&mut m, mesh, e, &me);
        let rigidity = [pieces[0].2, pieces[pieces.len() - 1].2];
        elements.push(Element {
            stiffness: ke,
            mass: me,
            rigidity,
        });
    }
    (k, m, elements)
}

/// Adds element `e`'s matrix onto the free DOFs of `global`.
fn add(global: &mut DMatrix<f64>, mesh: &Mesh, e: usize, local: &ElementMatrix) {
    for (r, row) in local.iter().enumerate() {
        let Some(i) = mesh.free_index(2 * e + r) else {
            continue;
        };
        for (c, value) in row.iter().enumerate() {
            if let Some(j) = mesh.free_index(2 * e + c) {
                global[(i, j)] += value;
            }
        }
    }
}
