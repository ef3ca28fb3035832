//! Elastic-plastic spring-dashpot rolling resistance, EPSD (Ai, Chen, Rotter & Ooi 2011, Powder Technology
//! 206:269, model C), in its spring-and-limit form (LIGGGHTS `rolling_friction epsd2`):
//! rolling stiffness `k_r = 2.25 S_n mu_r^2 R*^2`, torque increment `dM = -k_r w_r dt`, `|M| <= mu_r R* |F_n|`.
//! The history is the torque, kept in the tangent plane like the tangential history. While the spring is
//! below its limit a viscous torque `-eta_r 2 sqrt(I_r k_r) w_r` damps the elastic rocking (Ai et al.'s
//! damping with f = 0 at full mobilisation); eta_r = 0.3 by default, the value Ai et al. recommend.
//!
//! Beyond Ai et al. and LIGGGHTS, the same spring-and-limit form about the normal resists twisting, the
//! relative spin `w_n = (w_rel . n) n` that neither the rolling torque (tangent plane only) nor the
//! tangential force (none at the contact point) resists: without it a sphere left spinning about the
//! normal of its only contact spins on for ever, and a settled bed keeps that energy (the observation of
//! `docs/epsd-bed.toml`: 4.65e-7 J held by lone spheres twisting on the floor). Mindlin's torsional
//! stiffness of a circular contact `k_tw = 16/3 G* a^3` and Lubkin's limit for a Hertzian pressure
//! `|M_tw| <= 3 pi / 16 mu a |F_n|` (Johnson, Contact Mechanics, 1985, sec. 7.3; a = sqrt(R* d) the
//! contact radius, mu the sliding friction), damped below the limit as the rolling spring is, with the
//! twisting inertia of two solid spheres, 2/7 of the rolling one.

use super::{RollingContact, RollingModel, turn_into_tangent_plane};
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

/// An EPSD contact's history: the rolling torque (tangent plane) and the twisting torque (about the
/// normal) [N m].
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpsdHistory {
    pub rolling: DVec3,
    pub twist: f64,
}

/// Twisting inertia over rolling inertia for solid spheres: I / (I + m R^2) = (2/5) / (7/5).
const TWIST_INERTIA_RATIO: f64 = 2.0 / 7.0;

impl RollingModel for Epsd {
    const NAME: &'static str = "epsd";
    const ENABLED: bool = true;
    type History = EpsdHistory;

    #[inline(always)]
    fn torque(&self, h: &mut EpsdHistory, pair: &PairParams, n: DVec3, w_rel: DVec3, c: &RollingContact, dt: f64) -> DVec3 {
        let w_n = w_rel.dot(n);
        let w_r = w_rel - n * w_n;
        let mut t = turn_into_tangent_plane(h.rolling, n);
        let mu_r_r = pair.rolling_friction * c.r_eff;
        let k_r = 2.25 * c.s_n * mu_r_r * mu_r_r;
        t -= w_r * (k_r * dt);
        let cap = mu_r_r * c.fn_abs;
        let t2 = t.length_squared();
        let rolling = if t2 > cap * cap {
            t *= cap / t2.sqrt();
            h.rolling = t;
            t
        } else {
            h.rolling = t;
            t - w_r * (self.damping_ratio * 2.0 * (c.rolling_inertia * k_r).sqrt())
        };
        rolling + n * self.twist(&mut h.twist, pair, w_n, c, dt)
    }
}

impl Epsd {
    /// The twisting torque about the normal [N m] (module doc), from the relative spin `w_n` [rad/s].
    #[inline(always)]
    fn twist(&self, m: &mut f64, pair: &PairParams, w_n: f64, c: &RollingContact, dt: f64) -> f64 {
        let a = c.contact_radius;
        let k_tw = 16.0 / 3.0 * pair.g_star * a * a * a;
        let cap = 3.0 * std::f64::consts::PI / 16.0 * pair.friction * a * c.fn_abs;
        let spring = *m - k_tw * w_n * dt;
        if spring.abs() > cap {
            *m = cap.copysign(spring);
            *m
        } else {
            *m = spring;
            spring - w_n * (self.damping_ratio * 2.0 * (TWIST_INERTIA_RATIO * c.rolling_inertia * k_tw).sqrt())
        }
    }
}
