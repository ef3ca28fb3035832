//! Constant directional torque rolling resistance (LIGGGHTS `rolling_friction cdt`; Ai et al. 2011 model A):
//! `M_r = -mu_r R* |F_n| w_r / |w_r|`, with `w_r` the relative angular velocity less its twist about n.
//! It needs no history; a body at rest sees a torque that flips with the sign of a tiny w_r (the model's
//! known chatter, which EPSD avoids).

use super::{RollingContact, RollingModel};
use crate::contact::material::PairParams;
use glam::DVec3;

#[derive(Debug, Clone, Copy, Default)]
pub struct ConstantDirectionalTorque;

impl RollingModel for ConstantDirectionalTorque {
    const NAME: &'static str = "cdt";
    const ENABLED: bool = true;
    type History = ();

    #[inline(always)]
    fn torque(&self, _: &mut (), pair: &PairParams, n: DVec3, w_rel: DVec3, c: &RollingContact, _dt: f64) -> DVec3 {
        let w_r = w_rel - n * w_rel.dot(n);
        let mag = w_r.length();
        if mag > 0.0 { w_r * (-pair.rolling_friction * c.r_eff * c.fn_abs / mag) } else { DVec3::ZERO }
    }
}
