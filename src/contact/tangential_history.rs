//! Mindlin tangential spring with history and a Coulomb cap (LIGGGHTS `tangential_model_history`;
//! Mindlin & Deresiewicz 1953 in the no-slip stiffness form `S_t = 8 G* sqrt(R* overlap)`).
//!
//! The history `xi` is the accumulated tangential displacement. Each step it is first turned into the
//! current tangent plane keeping its length (the contact frame rotates with the pair), then
//! `xi += v_t dt`, `F_t = -S_t xi - gamma_t v_t`. If the spring force exceeds `mu |F_n|` the contact slides:
//! the force is the spring force scaled to the cap and `xi` is reset to match it (`xi = -F_t / S_t`).

use super::{TangentialModel, turn_into_tangent_plane};
use glam::DVec3;

#[derive(Debug, Clone, Copy, Default)]
pub struct MindlinHistory;

impl TangentialModel for MindlinHistory {
    const NAME: &'static str = "history";
    const ENABLED: bool = true;
    type History = DVec3;

    #[inline(always)]
    fn force(&self, xi: &mut DVec3, n: DVec3, v_t: DVec3, s_t: f64, gamma_t: f64, friction: f64, f_n: f64, dt: f64) -> (DVec3, bool) {
        // LIGGGHTS' cap: mu |F_n|, so friction acts also while the damped normal force pulls
        let friction_cap = friction * f_n.abs();
        let x = turn_into_tangent_plane(*xi, n) + v_t * dt;
        let spring = x * -s_t;
        let spring2 = spring.length_squared();
        if spring2 > friction_cap * friction_cap {
            let ratio = friction_cap / spring2.sqrt();
            // xi = -F_t / S_t = x ratio (the spring is -S_t x): no division by S_t
            *xi = x * ratio;
            (spring * ratio, true)
        } else {
            *xi = x;
            (spring - v_t * gamma_t, false)
        }
    }
}
