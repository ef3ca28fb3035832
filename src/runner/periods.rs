//! The run stage's machine samples reduced to sums per shaft period, as they come: the summary's
//! first-harmonic fit and per-period flow need only these sums, so a run's memory grows by one record a
//! shaft period (about 250 bytes) instead of one sample a timeseries row, and a checkpoint stays small.
//!
//! The fit of `c + a cos(psi) + b sin(psi)` to a coordinate over a window is the least-squares solution of
//! the normal equations `(sum r r^T) x = sum r y` with `r = (1, cos psi, sin psi)`; both sums add over
//! periods, so the window's system is the sum of its periods' systems.

use serde::{Deserialize, Serialize};

/// One shaft period's sums.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct PeriodSums {
    pub samples: u32,
    /// The symmetric `sum r r^T`: entries 00, 01, 02, 11, 12, 22.
    pub rr: [f64; 6],
    /// `sum r y` for each of the six coordinates (CG displacement x, y, z; rotation vector x, y, z).
    pub ry: [[f64; 3]; 6],
    pub circulation: f64,
    pub rollover: f64,
}

impl PeriodSums {
    fn add(&mut self, shaft: f64, coords: &[f64; 6], circulation: f64, rollover: f64) {
        let r = [1.0, shaft.cos(), shaft.sin()];
        let rr = [r[0] * r[0], r[0] * r[1], r[0] * r[2], r[1] * r[1], r[1] * r[2], r[2] * r[2]];
        for (s, x) in self.rr.iter_mut().zip(rr) {
            *s += x;
        }
        for (s, &y) in self.ry.iter_mut().zip(coords) {
            for (sj, rj) in s.iter_mut().zip(r) {
                *sj += rj * y;
            }
        }
        self.circulation += circulation;
        self.rollover += rollover;
        self.samples += 1;
    }

    fn merge(&mut self, o: &PeriodSums) {
        for (s, x) in self.rr.iter_mut().zip(o.rr) {
            *s += x;
        }
        for (s, y) in self.ry.iter_mut().zip(o.ry) {
            for (sj, yj) in s.iter_mut().zip(y) {
                *sj += yj;
            }
        }
        self.samples += o.samples;
    }
}

/// What [`PeriodLog::fit`] finds over the last whole periods.
#[derive(Debug, Clone, PartialEq)]
pub struct PeriodFit {
    /// Whole periods fitted over.
    pub periods: usize,
    /// First-harmonic amplitude and phase lag of each coordinate (`y = A cos(psi - lag)`).
    pub amplitude: [f64; 6],
    pub phase: [f64; 6],
    /// Each period's mean circulation and roll-over speed [m/s].
    pub circulation: Vec<f64>,
    pub rollover: Vec<f64>,
}

/// The periods so far: those ended, and the one under way. A sample at `t` belongs to the period
/// `(t0 + k T, t0 + (k + 1) T]` (the first sample, at `t0`, to period 0).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PeriodLog {
    /// The shaft period T [s]; 0 where the machine has no shaft speed (nothing is kept then).
    pub period: f64,
    pub t0: Option<f64>,
    pub ended: Vec<PeriodSums>,
    pub open: PeriodSums,
    /// Time of the last sample [s].
    pub last: f64,
}

/// A sample this close to a period's end (in periods) counts as on it: the sampling times are sums of dt.
const EDGE: f64 = 1e-9;

impl PeriodLog {
    pub fn new(omega: Option<f64>) -> Self {
        let period = omega.filter(|w| *w > 0.0 && w.is_finite()).map_or(0.0, |w| std::f64::consts::TAU / w);
        PeriodLog { period, ..Default::default() }
    }

    pub fn push(&mut self, t: f64, shaft: f64, coords: &[f64; 6], circulation: f64, rollover: f64) {
        if self.period <= 0.0 {
            return;
        }
        let t0 = *self.t0.get_or_insert(t);
        let index = (((t - t0) / self.period - EDGE).ceil().max(1.0) as usize) - 1;
        while self.ended.len() < index {
            self.ended.push(std::mem::take(&mut self.open));
        }
        self.open.add(shaft, coords, circulation, rollover);
        self.last = t;
    }

    /// The whole periods so far, the one under way included when the last sample ends it.
    fn whole(&self) -> Vec<PeriodSums> {
        let mut all = self.ended.clone();
        if let Some(t0) = self.t0
            && (self.last - t0) / self.period >= (self.ended.len() + 1) as f64 - EDGE
        {
            all.push(self.open);
        }
        all
    }

    /// Over the last whole periods, at most the second half of the run: how many, the first-harmonic
    /// amplitude and phase lag of each coordinate (`y = A cos(psi - lag)`), and each period's mean
    /// circulation and roll-over speed [m/s].
    pub fn fit(&self) -> Option<PeriodFit> {
        let whole = self.whole();
        let n = whole.len() / 2;
        if self.period <= 0.0 || n == 0 {
            return None;
        }
        let window = &whole[whole.len() - n..];
        let mut sum = PeriodSums::default();
        for p in window {
            sum.merge(p);
        }
        let (mut amp, mut phase) = ([0.0; 6], [0.0; 6]);
        if sum.samples >= 4 {
            let m = sum.rr;
            let rr = nalgebra::Matrix3::new(m[0], m[1], m[2], m[1], m[3], m[4], m[2], m[4], m[5]);
            let lu = rr.lu();
            for k in 0..6 {
                if let Some(x) = lu.solve(&nalgebra::Vector3::from(sum.ry[k])) {
                    amp[k] = (x[1] * x[1] + x[2] * x[2]).sqrt();
                    // y = A cos(psi - lag): a = A cos lag, b = A sin lag
                    phase[k] = x[2].atan2(x[1]);
                }
            }
        }
        let mean = |p: &PeriodSums, x: f64| x / p.samples.max(1) as f64;
        let circulation = window.iter().filter(|p| p.samples > 0).map(|p| mean(p, p.circulation)).collect();
        let rollover = window.iter().filter(|p| p.samples > 0).map(|p| mean(p, p.rollover)).collect();
        Some(PeriodFit { periods: n, amplitude: amp, phase, circulation, rollover })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pure harmonic sampled 20 times a period comes back with its amplitude and lag (to rounding), over
    /// the second half of the run, and the per-period flow is each period's mean.
    #[test]
    fn the_sums_fit_a_harmonic_over_the_second_half() {
        let omega = 146.9;
        let mut log = PeriodLog::new(Some(omega));
        let period = std::f64::consts::TAU / omega;
        let dt = period / 20.0;
        for k in 0..=200 {
            let t = 1.0 + k as f64 * dt;
            let psi = omega * (t - 1.0);
            let y = 2e-3 * (psi - 0.7).cos() + 1e-4;
            log.push(t, psi, &[y, 0.0, 0.0, 0.0, 0.0, y * 0.5], k as f64, 1.0);
        }
        let PeriodFit { periods: n, amplitude: amp, phase, circulation: circ, rollover: roll } = log.fit().unwrap();
        assert_eq!(n, 5, "10 whole periods: the last 5");
        assert!((amp[0] - 2e-3).abs() < 1e-12 && (phase[0] - 0.7).abs() < 1e-9, "{amp:?} {phase:?}");
        assert!((amp[5] - 1e-3).abs() < 1e-12);
        // period 5 holds samples 101..=120: mean 110.5
        assert_eq!(circ.len(), 5);
        assert!((circ[0] - 110.5).abs() < 1e-9 && roll.iter().all(|r| (*r - 1.0).abs() < 1e-12), "{circ:?}");
    }
}
