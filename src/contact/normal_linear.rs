//! Linear spring-dashpot normal contact (Cundall & Strack 1979): `F_n = k overlap`, `S_n = k`.
//! Damping `gamma_n = -2 beta sqrt(k m*)`, the critical-damping fraction that gives restitution `e` exactly
//! for a linear oscillator (e = exp(-zeta pi / sqrt(1 - zeta^2)), zeta = -beta).

use super::NormalModel;
use crate::contact::material::PairParams;

#[derive(Debug, Clone, Copy)]
pub struct LinearSpring {
    /// Normal stiffness k [N/m], the same for every pair.
    pub stiffness: f64,
}

impl NormalModel for LinearSpring {
    const NAME: &'static str = "linear";
    const DAMPING_FACTOR: f64 = 2.0;

    #[inline(always)]
    fn elastic(&self, _pair: &PairParams, overlap: f64, _r_eff: f64) -> (f64, f64) {
        (self.stiffness * overlap, self.stiffness)
    }

    fn potential(&self, _pair: &PairParams, overlap: f64, _r_eff: f64) -> f64 {
        0.5 * self.stiffness * overlap * overlap
    }

    fn linear_stiffness_bound(&self) -> Option<f64> {
        Some(self.stiffness)
    }
}
