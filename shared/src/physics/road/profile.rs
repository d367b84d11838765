//! A road profile sampled on a uniform grid, with heights and slopes at the nodes, looked up by
//! cubic Hermite interpolation (exact to `O(h^4)` in height, `O(h^3)` in slope). Every road kind
//! is reduced to this once per run, so the time loop pays a few flops per axle per step.

/// A position on a profile's grid, with its interpolation weights: what a lookup computes from
/// the grid alone, shared by every lane of [`LaneProfiles`].
#[derive(Debug, Clone, Copy, PartialEq)]
enum Spot {
    /// Before the first or after the last node: level continuation at node `i`.
    Node(usize),
    /// Between nodes `i` and `i + 1`, with the cubic Hermite weights of the two heights and
    /// slopes for the height (`[y0, h g0, y1, h g1]`) and for the slope (`[y0 - y1, h g0, h g1]`,
    /// before the division by `h`).
    Between {
        /// The node before.
        i: usize,
        /// Height weights.
        height: [f64; 4],
        /// Slope weights.
        slope: [f64; 3],
    },
}

/// Heights and slopes at `x0 + i h`.
#[derive(Debug, Clone, PartialEq)]
pub struct SampledProfile {
    /// Position of sample 0 (m, bridge coordinates: 0 at the left support).
    pub x0: f64,
    /// Spacing (m).
    pub h: f64,
    /// `1 / h` (1/m).
    pub inv_h: f64,
    /// Heights (m, positive upward).
    pub height: Vec<f64>,
    /// Slopes `dr/dx` (-).
    pub slope: Vec<f64>,
}

impl SampledProfile {
    /// Height (m) and slope (-) at `x` (m); level continuation outside the samples.
    #[inline(always)]
    pub fn eval(&self, x: f64) -> (f64, f64) {
        match locate(self.x0, self.inv_h, self.height.len(), x) {
            Spot::Node(i) => (self.height[i], 0.0),
            Spot::Between {
                i,
                height: w,
                slope: dw,
            } => {
                // One bounds check per array for the two nodes around `x` (0 <= i < last).
                let y = *self.height[i..].first_chunk::<2>().expect("i < last");
                let g = *self.slope[i..].first_chunk::<2>().expect("i < last");
                hermite(&w, &dw, y, g, self.h, self.inv_h)
            }
        }
    }

    /// The same profile on a grid `parts` times finer: each cell split into `parts` equal cells
    /// whose nodes take the cubic's heights and slopes, so that the lookup gives the same cubic
    /// (to rounding) and the old nodes keep their bits.
    pub fn refined(&self, parts: usize) -> Self {
        if parts <= 1 {
            return self.clone();
        }
        let cells = self.height.len().saturating_sub(1);
        let mut height = Vec::with_capacity(cells * parts + 1);
        let mut slope = Vec::with_capacity(cells * parts + 1);
        // The weights of the inner nodes, the same in every cell.
        let inner: Vec<_> = (1..parts)
            .map(|j| weights(j as f64 / parts as f64))
            .collect();
        for i in 0..cells {
            let (y, g) = (
                [self.height[i], self.height[i + 1]],
                [self.slope[i], self.slope[i + 1]],
            );
            height.push(y[0]);
            slope.push(g[0]);
            for (w, dw) in &inner {
                let (r, dr) = hermite(w, dw, y, g, self.h, self.inv_h);
                height.push(r);
                slope.push(dr);
            }
        }
        height.extend(self.height.last());
        slope.extend(self.slope.last());
        let h = self.h / parts as f64;
        Self {
            x0: self.x0,
            h,
            inv_h: 1.0 / h,
            height,
            slope,
        }
    }

    /// Heights only, from linear interpolation of measured samples `(x, r)` onto a grid of
    /// spacing `h` over `[lo, hi]`, smoothed by a moving average of length `envelope` (m), with
    /// slopes by central differences.
    pub fn from_measured(x: &[f64], r: &[f64], lo: f64, hi: f64, h: f64, envelope: f64) -> Self {
        let n = ((hi - lo) / h).ceil() as usize + 1;
        let mut j = 0;
        let raw: Vec<f64> = (0..n)
            .map(|i| {
                let p = lo + i as f64 * h;
                if p <= x[0] {
                    return r[0];
                }
                if p >= x[x.len() - 1] {
                    return r[r.len() - 1];
                }
                while x[j + 1] < p {
                    j += 1;
                }
                let t = (p - x[j]) / (x[j + 1] - x[j]);
                r[j] + t * (r[j + 1] - r[j])
            })
            .collect();
        let height = super::envelope::moving_average(&raw, h, envelope);
        let slope = (0..n)
            .map(|i| {
                let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
                if a == b {
                    0.0
                } else {
                    (height[b] - height[a]) / ((b - a) as f64 * h)
                }
            })
            .collect();
        Self {
            x0: lo,
            h,
            inv_h: 1.0 / h,
            height,
            slope,
        }
    }
}

/// Height (m) and slope (-) between two nodes `h` (m) apart (`inv_h = 1 / h`) with heights `y`
/// (m) and slopes `g` (-), from a spot's weights: height `w`, slope `dw` ([`Spot::Between`]).
#[inline(always)]
fn hermite(
    w: &[f64; 4],
    dw: &[f64; 3],
    y: [f64; 2],
    g: [f64; 2],
    h: f64,
    inv_h: f64,
) -> (f64, f64) {
    let (d0, d1) = (g[0] * h, g[1] * h);
    let r = w[0] * y[0] + w[1] * d0 + w[2] * y[1] + w[3] * d1;
    let dr = (dw[0] * (y[0] - y[1]) + dw[1] * d0 + dw[2] * d1) * inv_h;
    (r, dr)
}

/// Where `x` (m) lies on the grid of `nodes` nodes from `x0` (m), `1 / inv_h` (m) apart, with
/// its cubic Hermite weights.
#[inline(always)]
fn locate(x0: f64, inv_h: f64, nodes: usize, x: f64) -> Spot {
    let s = (x - x0) * inv_h;
    let last = nodes - 1;
    if s <= 0.0 {
        return Spot::Node(0);
    }
    if s >= last as f64 {
        return Spot::Node(last);
    }
    let i = s as usize;
    let (height, slope) = weights(s - i as f64);
    Spot::Between { i, height, slope }
}

/// The cubic Hermite weights at the fraction `t` of a cell: of the height (`[y0, h g0, y1, h
/// g1]`) and of the slope (`[y0 - y1, h g0, h g1]`, before the division by `h`).
#[inline(always)]
fn weights(t: f64) -> ([f64; 4], [f64; 3]) {
    let t2 = t * t;
    let t3 = t2 * t;
    (
        [
            2.0 * t3 - 3.0 * t2 + 1.0,
            t3 - 2.0 * t2 + t,
            -2.0 * t3 + 3.0 * t2,
            t3 - t2,
        ],
        [
            6.0 * t2 - 6.0 * t,
            3.0 * t2 - 4.0 * t + 1.0,
            3.0 * t2 - 2.0 * t,
        ],
    )
}

/// The profiles of `L` runs on one grid (the roads of runs at one speed), interleaved node by
/// node so that one lookup serves every run with a few vector operations: each lane's height
/// and slope are bit for bit [`SampledProfile::eval`] of its own profile.
#[derive(Debug, Clone)]
pub struct LaneProfiles<const L: usize> {
    x0: f64,
    h: f64,
    inv_h: f64,
    /// Per node, per run: height (m).
    height: Vec<[f64; L]>,
    /// Per node, per run: slope (-).
    slope: Vec<[f64; L]>,
}

// Lane loops index several arrays by the same lane, and vectorise over the lanes.
#[allow(clippy::needless_range_loop)]
impl<const L: usize> LaneProfiles<L> {
    /// The profiles interleaved, or `None` unless every lane has one and all share the first
    /// one's grid (origin, spacing, length), bit for bit.
    pub fn new(profiles: &[Option<&SampledProfile>; L]) -> Option<Self> {
        let first = (*profiles.first()?)?;
        let same_grid = |p: &SampledProfile| {
            p.x0.to_bits() == first.x0.to_bits()
                && p.h.to_bits() == first.h.to_bits()
                && p.inv_h.to_bits() == first.inv_h.to_bits()
                && p.height.len() == first.height.len()
        };
        if !profiles.iter().all(|p| p.is_some_and(same_grid)) {
            return None;
        }
        let every: [&SampledProfile; L] =
            std::array::from_fn(|l| profiles[l].expect("every lane has a profile"));
        let interleave = |of: fn(&SampledProfile) -> &[f64]| {
            (0..first.height.len())
                .map(|i| std::array::from_fn(|l| of(every[l])[i]))
                .collect()
        };
        Some(Self {
            x0: first.x0,
            h: first.h,
            inv_h: first.inv_h,
            height: interleave(|p| &p.height),
            slope: interleave(|p| &p.slope),
        })
    }

    /// Every run's height (m) and slope (-) at `x` (m): the place on the grid and its weights
    /// found once, as [`SampledProfile::eval`] finds them, and applied to every lane.
    #[inline(always)]
    pub fn eval(&self, x: f64) -> ([f64; L], [f64; L]) {
        match locate(self.x0, self.inv_h, self.height.len(), x) {
            Spot::Node(i) => (self.height[i], [0.0; L]),
            Spot::Between {
                i,
                height: w,
                slope: dw,
            } => {
                let [y0, y1] = *self.height[i..].first_chunk::<2>().expect("i < last");
                let [g0, g1] = *self.slope[i..].first_chunk::<2>().expect("i < last");
                let (mut r, mut dr) = ([0.0; L], [0.0; L]);
                for l in 0..L {
                    let (y, g) = ([y0[l], y1[l]], [g0[l], g1[l]]);
                    (r[l], dr[l]) = hermite(&w, &dw, y, g, self.h, self.inv_h);
                }
                (r, dr)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_lookup_reproduces_a_cubic_exactly() {
        let f = |x: f64| 0.1 * x * x * x - 0.4 * x * x + x - 2.0;
        let df = |x: f64| 0.3 * x * x - 0.8 * x + 1.0;
        let h = 0.5;
        let p = SampledProfile {
            x0: -1.0,
            h,
            inv_h: 1.0 / h,
            height: (0..20).map(|i| f(-1.0 + i as f64 * h)).collect(),
            slope: (0..20).map(|i| df(-1.0 + i as f64 * h)).collect(),
        };
        for x in [-0.9, 0.123, 3.7, 8.2] {
            let (r, dr) = p.eval(x);
            assert!((r - f(x)).abs() < 1e-12 && (dr - df(x)).abs() < 1e-12);
        }
        assert_eq!(p.eval(-5.0), (f(-1.0), 0.0));
    }

    #[test]
    fn measured_samples_are_interpolated_linearly() {
        let p = SampledProfile::from_measured(
            &[0.0, 1.0, 3.0],
            &[0.0, 0.01, -0.01],
            -1.0,
            4.0,
            0.01,
            0.0,
        );
        assert!((p.eval(0.5).0 - 0.005).abs() < 1e-9);
        assert!((p.eval(2.0).0 - 0.0).abs() < 1e-9);
        assert!((p.eval(3.5).0 + 0.01).abs() < 1e-12);
        assert!((p.eval(-0.5).0).abs() < 1e-12);
    }
}
