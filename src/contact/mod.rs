//! Contact laws composed from a normal, a tangential and a rolling part, as LIGGGHTS composes
//! `pair_style gran model hertz tangential history rolling_friction cdt`.
//!
//! Each part is a type implementing one trait; the `Off` parts are zero-sized with `()` history, so a
//! frictionless scene's loop has no tangential code and its contact history takes no memory.
//! [`ContactLaw`] is generic over the three parts and is monomorphised per combination.
//!
//! Sign conventions: the normal `n` points from body j to body i (a wall is always j); `overlap` > 0 in
//! contact; `v_rel` is the velocity of i's contact point relative to j's; forces returned act on i.

pub mod material;
mod normal_hertz;
mod normal_linear;
mod normal_tabular;
mod rolling_cdt;
mod rolling_epsd;
mod tangential_coulomb;
mod tangential_history;

pub use normal_hertz::Hertz;
pub use normal_linear::LinearSpring;
pub use normal_tabular::TabularCurve;
pub use rolling_cdt::ConstantDirectionalTorque;
pub use rolling_epsd::{Epsd, EpsdHistory};
pub use tangential_coulomb::CoulombCapped;
pub use tangential_history::MindlinHistory;

use glam::DVec3;
use material::PairParams;

/// Normal elastic law plus the restitution-derived damping that goes with it.
pub trait NormalModel: Send + Sync + Clone + 'static {
    const NAME: &'static str;
    /// Damping coefficient is `gamma = -DAMPING_FACTOR * beta * sqrt(S m*)` (2 sqrt(5/6) for Hertz-type
    /// laws, LIGGGHTS normal_model_hertz; 2 for a linear spring, which then gives `e` exactly).
    const DAMPING_FACTOR: f64;
    /// Elastic force [N] (>= 0) and the contact stiffness S_n = dF/d(overlap) [N/m].
    fn elastic(&self, pair: &PairParams, overlap: f64, r_eff: f64) -> (f64, f64);
    /// Elastic energy stored at an overlap, the integral of the elastic force [J].
    fn potential(&self, pair: &PairParams, overlap: f64, r_eff: f64) -> f64;
    /// The largest stiffness the law can reach at a given overlap scale, for time-step estimates
    /// (`None`: use the Hertz contact time).
    fn linear_stiffness_bound(&self) -> Option<f64> {
        None
    }
}

/// Tangential (friction) part; its history is kept per contact.
pub trait TangentialModel: Send + Sync + Clone + Default + 'static {
    const NAME: &'static str;
    const ENABLED: bool;
    type History: Copy + Default + PartialEq + Send + Sync + std::fmt::Debug + serde::Serialize + serde::de::DeserializeOwned + 'static;
    /// Returns the tangential force on i, and whether the contact slides (the Coulomb cap holds). `s_t`
    /// stiffness, `gamma_t` damping coefficient, `friction` the pair's sliding friction and `f_n` the
    /// signed normal force (> 0 repulsive), from which each law makes its own cap.
    #[allow(clippy::too_many_arguments)]
    fn force(&self, history: &mut Self::History, n: DVec3, v_t: DVec3, s_t: f64, gamma_t: f64, friction: f64, f_n: f64, dt: f64) -> (DVec3, bool);
}

/// Rolling-resistance part; returns a torque on i (j gets the opposite).
pub trait RollingModel: Send + Sync + Clone + Default + 'static {
    const NAME: &'static str;
    const ENABLED: bool;
    type History: Copy + Default + PartialEq + Send + Sync + std::fmt::Debug + serde::Serialize + serde::de::DeserializeOwned + 'static;
    fn torque(&self, history: &mut Self::History, pair: &PairParams, n: DVec3, w_rel: DVec3, contact: &RollingContact, dt: f64) -> DVec3;
}

/// What a rolling model reads of a contact besides its pair and its relative motion.
#[derive(Debug, Clone, Copy)]
pub struct RollingContact {
    /// Effective radius R* [m].
    pub r_eff: f64,
    /// Contact radius sqrt(R* d) [m].
    pub contact_radius: f64,
    /// Rolling inertia (see [`ContactKinematics::rolling_inertia`]) [kg m^2].
    pub rolling_inertia: f64,
    /// Normal stiffness S_n [N/m].
    pub s_n: f64,
    /// |F_n| [N].
    pub fn_abs: f64,
}

/// Turns a history vector into the tangent plane of `n`, keeping its length: the contact frame turns
/// with the pair, and the spring's stretch must turn with it (LIGGGHTS' shear-history rotation).
#[inline(always)]
pub fn turn_into_tangent_plane(v: DVec3, n: DVec3) -> DVec3 {
    let normal_part = v.dot(n);
    if normal_part == 0.0 {
        return v;
    }
    let len2 = v.length_squared();
    let t = v - n * normal_part;
    let new_len2 = t.length_squared();
    // scale = sqrt(len2 / new_len2) = 1/sqrt(1 - u), u = normal_part^2 / len2. The normal turns by about
    // |omega| dt a step, so u is ~1e-8, and 1 + u/2 + 3u^2/8 is exact to (5/16) u^3 < 1e-18 for u < 1e-6:
    // no square root in the common case.
    let np2 = normal_part * normal_part;
    if np2 < 1e-6 * len2 {
        let u = np2 / len2;
        t * (1.0 + u * (0.5 + 0.375 * u))
    } else if new_len2 > 0.0 {
        t * (len2 / new_len2).sqrt()
    } else {
        t
    }
}

/// No friction: no code, no history.
#[derive(Debug, Clone, Copy, Default)]
pub struct TangentialOff;

impl TangentialModel for TangentialOff {
    const NAME: &'static str = "off";
    const ENABLED: bool = false;
    type History = ();
    #[inline(always)]
    fn force(&self, _: &mut (), _: DVec3, _: DVec3, _: f64, _: f64, _: f64, _: f64, _: f64) -> (DVec3, bool) {
        (DVec3::ZERO, false)
    }
}

/// No rolling resistance: no code, no history.
#[derive(Debug, Clone, Copy, Default)]
pub struct RollingOff;

impl RollingModel for RollingOff {
    const NAME: &'static str = "off";
    const ENABLED: bool = false;
    type History = ();
    #[inline(always)]
    fn torque(&self, _: &mut (), _: &PairParams, _: DVec3, _: DVec3, _: &RollingContact, _: f64) -> DVec3 {
        DVec3::ZERO
    }
}

/// Geometry and kinematics of one contact, as the law needs them.
#[derive(Debug, Clone, Copy)]
pub struct ContactKinematics {
    /// Unit normal from j to i.
    pub n: DVec3,
    /// Overlap [m], > 0.
    pub overlap: f64,
    /// Effective radius R* [m].
    pub r_eff: f64,
    /// Effective mass m* [kg].
    pub m_eff: f64,
    /// Velocity of i's contact point relative to j's [m/s].
    pub v_rel: DVec3,
    /// Angular velocity of i relative to j [rad/s].
    pub w_rel: DVec3,
    /// Rolling inertia about the contact, 1 / (1/(I_i + m_i R_i^2) + 1/(I_j + m_j R_j^2)) (Ai et al. 2011);
    /// only formed when the law has a rolling part [kg m^2].
    pub rolling_inertia: f64,
}

/// What a contact does to body i (body j gets -force and its own torque from the caller).
#[derive(Debug, Clone, Copy, Default)]
pub struct ContactResponse {
    /// Total force on i [N].
    pub force: DVec3,
    /// Tangential part of `force` (its moment arm gives the torques) [N].
    pub tangential: DVec3,
    /// Rolling-resistance torque on i [N m]; j gets the opposite.
    pub rolling_torque: DVec3,
    /// Signed normal force magnitude (> 0 repulsive) [N].
    pub normal_force: f64,
    /// Its elastic part [N]: `normal_force - normal_elastic` is the damping (and any clamp), whose power
    /// against the normal velocity is what the contact dissipates normally.
    pub normal_elastic: f64,
    /// Whether the tangential force is at the Coulomb cap (gross sliding) this step.
    pub sliding: bool,
}

/// A contact law composed from its three parts.
#[derive(Debug, Clone)]
pub struct ContactLaw<N, T, R> {
    pub normal: N,
    pub tangential: T,
    pub rolling: R,
    /// Whether the damped normal force may turn attractive at the end of a contact. `true` reproduces the
    /// input restitution exactly (and is LIGGGHTS' default, no `limitForce`); `false` clamps the force at 0,
    /// which makes rebound livelier at low restitution (e = 0.1 comes out near 0.25).
    pub attractive: bool,
}

/// A contact law's name, as summaries print it and checkpoints compare it (both engines).
pub fn law_name(normal: &str, tangential: &str, rolling: &str, attractive: bool) -> String {
    format!("normal {normal} tangential {tangential} rolling {rolling}{}", if attractive { "" } else { " (normal force clamped >= 0)" })
}

/// Per-contact history of a composed law.
pub type History<T, R> = (<T as TangentialModel>::History, <R as RollingModel>::History);

impl<N: NormalModel, T: TangentialModel, R: RollingModel> ContactLaw<N, T, R> {
    pub fn name(&self) -> String {
        law_name(N::NAME, T::NAME, R::NAME, self.attractive)
    }

    /// Evaluates the contact, updating its history.
    #[inline(always)]
    pub fn respond(&self, history: &mut History<T, R>, pair: &PairParams, k: &ContactKinematics, dt: f64) -> ContactResponse {
        let n = k.n;
        let (f_elastic, s_n) = self.normal.elastic(pair, k.overlap, k.r_eff);
        let v_n = k.v_rel.dot(n);
        // gamma_n = -c beta sqrt(S_n m*) >= 0 (beta <= 0); the damping opposes the normal velocity.
        let sqrt_sm = (s_n * k.m_eff).sqrt();
        let gamma_n = -N::DAMPING_FACTOR * pair.beta * sqrt_sm;
        let mut f_n = f_elastic - gamma_n * v_n;
        if !self.attractive && f_n < 0.0 {
            f_n = 0.0;
        }
        let mut force = n * f_n;
        let mut tangential = DVec3::ZERO;
        let mut sliding = false;
        if T::ENABLED {
            let v_t = k.v_rel - n * v_n;
            let s_t = pair.kt_over_kn * s_n;
            let gamma_t = gamma_n * pair.sqrt_kt_over_kn;
            (tangential, sliding) = self.tangential.force(&mut history.0, n, v_t, s_t, gamma_t, pair.friction, f_n, dt);
            force += tangential;
        }
        let mut rolling_torque = DVec3::ZERO;
        if R::ENABLED {
            let contact =
                RollingContact { r_eff: k.r_eff, contact_radius: (k.r_eff * k.overlap).sqrt(), rolling_inertia: k.rolling_inertia, s_n, fn_abs: f_n.abs() };
            rolling_torque = self.rolling.torque(&mut history.1, pair, n, k.w_rel, &contact, dt);
        }
        ContactResponse { force, tangential, rolling_torque, normal_force: f_n, normal_elastic: f_elastic, sliding }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Both branches (series for a small turn, exact rescale for a large one) keep the length to round-off
    /// and leave no normal part.
    #[test]
    fn turning_into_the_tangent_plane_keeps_the_length() {
        let v = DVec3::new(0.3e-4, -1.1e-4, 0.7e-4);
        for tilt in [1e-9, 1e-6, 1e-4, 3e-3, 0.2, 1.0] {
            // a normal nearly perpendicular to v, off by `tilt` rad
            let perp = v.any_orthonormal_vector();
            let n = (perp + v.normalize() * tilt).normalize();
            let t = turn_into_tangent_plane(v, n);
            assert!((t.length() / v.length() - 1.0).abs() < 4e-15, "tilt {tilt}: length ratio {}", t.length() / v.length());
            assert!(t.dot(n).abs() < 1e-15 * v.length(), "tilt {tilt}: normal part {}", t.dot(n));
        }
    }
}
