//! Mindlin tangential spring with history whose whole force, spring and damping, obeys Coulomb's law:
//! `|F_t| <= mu max(F_n, 0)` at every step.
//!
//! As in [`super::MindlinHistory`], the history `xi` is turned into the current tangent plane keeping its
//! length, then `xi += v_t dt` and the trial force is `F = -S_t xi - gamma_t v_t` (`gamma_t = 0` with
//! `damped = false`). Where `|F| > mu max(F_n, 0)` the contact slides: `F` is scaled onto the cap, and the
//! spring is set to carry it, `xi = -F / S_t`, as LIGGGHTS resets it. (Luding's variant, Granular Matter
//! 10:235, 2008, which leaves the dashpot's share in the spring, `xi = -(F + gamma_t v_t) / S_t`, falls
//! below the cap while a fast-slipping contact loads, since the dashpot's coefficient grows more slowly
//! than the stiffness: 0.91 of mu times the normal impulse in `tests/tangential.rs`'s first impact.)
//!
//! The differences from LIGGGHTS' `tangential_model_history`, which compares only the spring with
//! `mu |F_n|`: the damping cannot push the force past the cap (in gross sliding the tangential impulse is
//! mu times the normal impulse, the rigid-body law; LIGGGHTS' is 1.11-1.13 times that in the same test), and a
//! pulling normal force (the attractive end of a damped contact) carries no friction.

use super::{TangentialModel, turn_into_tangent_plane};
use glam::DVec3;

#[derive(Debug, Clone, Copy)]
pub struct CoulombCapped {
    /// Whether the tangential dashpot `-gamma_t v_t` acts (true: LIGGGHTS' damping coefficient).
    pub damped: bool,
}

impl Default for CoulombCapped {
    fn default() -> Self {
        CoulombCapped { damped: true }
    }
}

impl TangentialModel for CoulombCapped {
    const NAME: &'static str = "coulomb";
    const ENABLED: bool = true;
    type History = DVec3;

    #[inline(always)]
    fn force(&self, xi: &mut DVec3, n: DVec3, v_t: DVec3, s_t: f64, gamma_t: f64, friction: f64, f_n: f64, dt: f64) -> (DVec3, bool) {
        let cap = friction * f_n.max(0.0);
        let x = turn_into_tangent_plane(*xi, n) + v_t * dt;
        let damping = if self.damped { v_t * gamma_t } else { DVec3::ZERO };
        let trial = x * -s_t - damping;
        let trial2 = trial.length_squared();
        if trial2 > cap * cap {
            let force = trial * (cap / trial2.sqrt());
            *xi = force * (-1.0 / s_t);
            (force, true)
        } else {
            *xi = x;
            (trial, false)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Whatever the spring's stretch and the slip speed, the force returned is at most mu max(F_n, 0),
    /// and none while the normal force pulls; below the cap it is the spring and the dashpot.
    #[test]
    fn the_whole_force_stays_on_or_under_the_cap() {
        let law = CoulombCapped::default();
        let n = DVec3::Z;
        for (stretch, slip, f_n) in [(1e-6, 0.0, 10.0), (1e-3, 0.5, 10.0), (0.0, 5.0, 10.0), (1e-3, 0.5, -2.0), (1e-9, 1e-4, 10.0)] {
            let mut xi = DVec3::new(stretch, 0.0, 0.0);
            let v_t = DVec3::new(slip, 0.0, 0.0);
            let (s_t, gamma_t, mu) = (1e5, 20.0, 0.4);
            let (f, sliding) = law.force(&mut xi, n, v_t, s_t, gamma_t, mu, f_n, 1e-6);
            let cap = mu * f_n.max(0.0);
            assert!(f.length() <= cap * (1.0 + 1e-12), "{stretch} {slip} {f_n}: |F| {} over the cap {cap}", f.length());
            if !sliding {
                let trial = -s_t * (stretch + slip * 1e-6) - gamma_t * slip;
                assert!((f.x - trial).abs() < 1e-12 * trial.abs().max(1.0), "{f:?} against {trial}");
            } else {
                // the spring then carries the cap
                assert!((-s_t * xi - f).length() < 1e-9 * cap.max(1.0));
            }
        }
    }
}
