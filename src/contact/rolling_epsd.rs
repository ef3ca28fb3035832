//! Elastic-plastic spring-dashpot rolling resistance, EPSD (Ai, Chen, Rotter & Ooi 2011, Powder Technology
//! 206:269, model C), in its spring-and-limit form (LIGGGHTS `rolling_friction epsd2`):
//! rolling stiffness `k_r = 2.25 S_n mu_r^2 R*^2`, torque increment `dM = -k_r w_r dt`, `|M| <= mu_r R* |F_n|`.
//! The history is the torque, kept in the tangent plane like the tangential history. While the spring is
//! below its limit a viscous torque `-eta_r 2 sqrt(I_r k_r) w_r` damps the elastic rocking (Ai et al.'s
//! damping with f = 0 at full mobilisation); eta_r = 0.3 by default, the value Ai et al. recommend.

use super::{RollingModel, turn_into_tangent_plane};
use crate::contact::material::PairParams;
use glam::DVec3;

#[derive(Debug, Clone, Copy)]
pub struct Epsd {
    /// Damping ratio eta_r of the rolling spring [-].
    pub damping_ratio: f64,
}

impl Default for Epsd {
    fn default() -> Self {
        Epsd { damping_ratio: 0.3 }
    }
}

impl RollingModel for Epsd {
    const NAME: &'static str = "epsd";
    const ENABLED: bool = true;
    type History = DVec3;

    #[inline(always)]
    fn torque(&self, m: &mut DVec3, pair: &PairParams, n: DVec3, w_rel: DVec3, r_eff: f64, rolling_inertia: f64, s_n: f64, fn_abs: f64, dt: f64) -> DVec3 {
        let w_r = w_rel - n * w_rel.dot(n);
        let mut t = turn_into_tangent_plane(*m, n);
        let mu_r_r = pair.rolling_friction * r_eff;
        let k_r = 2.25 * s_n * mu_r_r * mu_r_r;
        t -= w_r * (k_r * dt);
        let cap = mu_r_r * fn_abs;
        let t2 = t.length_squared();
        if t2 > cap * cap {
            t *= cap / t2.sqrt();
            *m = t;
            t
        } else {
            *m = t;
            t - w_r * (self.damping_ratio * 2.0 * (rolling_inertia * k_r).sqrt())
        }
    }
}
