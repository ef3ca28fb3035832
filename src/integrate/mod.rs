//! Time integration of the spheres.
//!
//! Velocity Verlet (Swope et al. 1982; LIGGGHTS `fix nve/sphere`): half kick, drift, forces, half kick.
//! Velocity-dependent forces (damping, friction) are evaluated with the half-step velocity, as LIGGGHTS
//! does. Symplectic Euler: forces at (x_n, v_n), full kick, then drift with the new velocity. Both take one
//! force evaluation per step, so their costs compare one to one.
//!
//! Gravity is applied here as an acceleration; the force arrays hold contact forces only.

pub mod rigid;
pub mod team;

use glam::DVec3;
use team::{DisjointMut, Team, for_each_task};

/// Particles per parallel task: large enough that scheduling is negligible, and fixed so that results do not
/// depend on the thread count.
pub const CHUNK: usize = 256;

/// The changes of velocity and angular velocity in a kick by `h`: `h (F/m + g)` and `h T/I`. One
/// expression for the engine's fused wall pass and for [`kick_drift`], which must agree bit for bit.
#[inline(always)]
pub fn half_kick(force: DVec3, torque: DVec3, inv_mass: f64, inv_inertia: f64, gravity: DVec3, h: f64) -> (DVec3, DVec3) {
    ((force * inv_mass + gravity) * h, torque * (inv_inertia * h))
}

/// `v += h (F/m + g)`, `w += h T/I`, then `x += dt v`, in one pass; returns whether a particle is now
/// farther than `limit` from its position in `reference` (the neighbour list's build positions).
#[allow(clippy::too_many_arguments)]
pub fn kick_drift(
    pos: &mut [DVec3],
    vel: &mut [DVec3],
    omega: &mut [DVec3],
    force: &[DVec3],
    torque: &[DVec3],
    inv_mass: &[f64],
    inv_inertia: &[f64],
    gravity: DVec3,
    h: f64,
    dt: f64,
    reference: &[DVec3],
    limit: f64,
    team: Option<&Team>,
) -> bool {
    let lim2 = limit * limit;
    let check = reference.len() == pos.len();
    let n = pos.len();
    let moved = std::sync::atomic::AtomicBool::new(!check);
    let (xs, vs, ws) = (DisjointMut::new(pos), DisjointMut::new(vel), DisjointMut::new(omega));
    for_each_task(team, n.div_ceil(CHUNK), &|c| {
        let (lo, hi) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
        // SAFETY: each task takes its own chunk [lo, hi)
        let (x, v, w) = unsafe { (xs.range(lo, hi), vs.range(lo, hi), ws.range(lo, hi)) };
        let mut far = false;
        for k in 0..x.len() {
            let g = lo + k;
            let (dv, dw) = half_kick(force[g], torque[g], inv_mass[g], inv_inertia[g], gravity, h);
            v[k] += dv;
            w[k] += dw;
            x[k] += v[k] * dt;
            if check {
                far |= (x[k] - reference[g]).length_squared() > lim2;
            }
        }
        if far {
            moved.store(true, std::sync::atomic::Ordering::Relaxed);
        }
    });
    moved.into_inner()
}
