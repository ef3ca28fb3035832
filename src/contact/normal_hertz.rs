//! Hertz normal contact (Hertz 1882; LIGGGHTS `normal_model_hertz`; Chung & Ooi 2011 eq. for F_n):
//! `F_n = 4/3 E* sqrt(R*) overlap^(3/2)`, stiffness `S_n = 2 E* sqrt(R* overlap)`, so `F_n = 2/3 S_n overlap`.
//! Damping `gamma_n = -2 sqrt(5/6) beta sqrt(S_n m*)` (Tsuji et al. 1992 form, as in LIGGGHTS), which gives
//! the input restitution exactly when the force may turn attractive.

use super::NormalModel;
use crate::contact::material::PairParams;

#[derive(Debug, Clone, Copy, Default)]
pub struct Hertz;

impl NormalModel for Hertz {
    const NAME: &'static str = "hertz";
    // 2 sqrt(5/6)
    const DAMPING_FACTOR: f64 = 1.825_741_858_350_553_8;

    #[inline(always)]
    fn elastic(&self, pair: &PairParams, overlap: f64, r_eff: f64) -> (f64, f64) {
        let s_n = 2.0 * pair.e_star * (r_eff * overlap).sqrt();
        (2.0 / 3.0 * s_n * overlap, s_n)
    }

    /// 8/15 E* sqrt(R*) d^(5/2).
    fn potential(&self, pair: &PairParams, overlap: f64, r_eff: f64) -> f64 {
        8.0 / 15.0 * pair.e_star * r_eff.sqrt() * overlap.powf(2.5)
    }
}
