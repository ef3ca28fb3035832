//! Time integration of the spheres.
//!
//! Velocity Verlet (Swope et al. 1982; LIGGGHTS `fix nve/sphere`): half kick, drift, forces, half kick.
//! Velocity-dependent forces (damping, friction) are evaluated with the half-step velocity, as LIGGGHTS
//! does. Symplectic Euler: forces at (x_n, v_n), full kick, then drift with the new velocity. Both take one
//! force evaluation per step, so their costs compare one to one.
//!
//! Gravity is applied here as an acceleration; the force arrays hold contact forces only.

use glam::DVec3;
use rayon::prelude::*;

/// Particles per parallel task: large enough that scheduling is negligible, and fixed so that results do not
/// depend on the thread count.
pub const CHUNK: usize = 1024;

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
    parallel: bool,
) -> bool {
    let lim2 = limit * limit;
    let check = reference.len() == pos.len();
    let body = |(c, ((x, v), w)): (usize, ((&mut [DVec3], &mut [DVec3]), &mut [DVec3]))| -> bool {
        let mut moved = !check;
        for k in 0..x.len() {
            let g = c * CHUNK + k;
            v[k] += (force[g] * inv_mass[g] + gravity) * h;
            w[k] += torque[g] * (inv_inertia[g] * h);
            x[k] += v[k] * dt;
            if check {
                moved |= (x[k] - reference[g]).length_squared() > lim2;
            }
        }
        moved
    };
    if parallel {
        pos.par_chunks_mut(CHUNK)
            .zip(vel.par_chunks_mut(CHUNK))
            .zip(omega.par_chunks_mut(CHUNK))
            .enumerate()
            .map(body)
            .reduce(|| false, |a, b| a | b)
    } else {
        pos.chunks_mut(CHUNK)
            .zip(vel.chunks_mut(CHUNK))
            .zip(omega.chunks_mut(CHUNK))
            .enumerate()
            .map(body)
            .fold(false, |a, b| a | b)
    }
}
