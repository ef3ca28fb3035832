//! Tabular force-overlap curve: the paper's "pressure-overclosure relationships in tabular form"
//! (ABAQUS/Explicit), here as force [N] against overlap [m], piecewise linear through (0, 0) and the given
//! points, extended past the last point with the last slope. `S_n` is the slope of the segment in use.
//! Damping as for Hertz, `gamma_n = -2 sqrt(5/6) beta sqrt(S_n m*)`.

use super::NormalModel;
use crate::contact::material::PairParams;
use std::sync::Arc;

#[derive(Debug, Clone)]
pub struct TabularCurve {
    /// Overlaps [m], strictly increasing, starting after 0.
    overlaps: Arc<[f64]>,
    /// Forces [N] at those overlaps, non-decreasing.
    forces: Arc<[f64]>,
    /// Slope of segment k (from point k-1, or the origin, to point k) [N/m].
    slopes: Arc<[f64]>,
}

impl TabularCurve {
    /// `points` must be validated (increasing overlaps > 0, non-decreasing forces >= 0).
    pub fn new(points: &[[f64; 2]]) -> Self {
        let overlaps: Vec<f64> = points.iter().map(|p| p[0]).collect();
        let forces: Vec<f64> = points.iter().map(|p| p[1]).collect();
        let mut slopes = Vec::with_capacity(points.len());
        let (mut x0, mut f0) = (0.0, 0.0);
        for p in points {
            slopes.push((p[1] - f0) / (p[0] - x0));
            x0 = p[0];
            f0 = p[1];
        }
        TabularCurve { overlaps: overlaps.into(), forces: forces.into(), slopes: slopes.into() }
    }
}

impl NormalModel for TabularCurve {
    const NAME: &'static str = "tabular";
    const DAMPING_FACTOR: f64 = 1.825_741_858_350_553_8;

    #[inline(always)]
    fn elastic(&self, _pair: &PairParams, overlap: f64, _r_eff: f64) -> (f64, f64) {
        // Tables are short (tens of points): a linear scan beats a binary search.
        let last = self.overlaps.len() - 1;
        let k = self.overlaps.iter().position(|&x| overlap <= x).unwrap_or(last);
        let (x0, f0) = if k == 0 { (0.0, 0.0) } else { (self.overlaps[k - 1], self.forces[k - 1]) };
        let s = self.slopes[k];
        (f0 + s * (overlap - x0), s)
    }

    /// The area under the piecewise-linear curve up to the overlap.
    fn potential(&self, _pair: &PairParams, overlap: f64, _r_eff: f64) -> f64 {
        let (mut x0, mut f0, mut e) = (0.0, 0.0, 0.0);
        for k in 0..self.overlaps.len() {
            let last = k + 1 == self.overlaps.len();
            let x1 = if last { overlap.max(self.overlaps[k]) } else { self.overlaps[k] };
            let x = overlap.min(x1);
            let f = f0 + self.slopes[k] * (x - x0);
            e += 0.5 * (f0 + f) * (x - x0);
            if overlap <= x1 {
                break;
            }
            x0 = self.overlaps[k];
            f0 = self.forces[k];
        }
        e
    }

    fn linear_stiffness_bound(&self) -> Option<f64> {
        Some(self.slopes.iter().cloned().fold(0.0, f64::max))
    }
}
