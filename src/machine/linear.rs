//! The machine's small-motion theory: the 6x6 mass, stiffness and damping matrices of the container about
//! its static equilibrium, the complex amplitude of the eccentric drive's load, and the steady forced
//! response `(K - w^2 M + i w C) q = f` (solved with nalgebra). The tests check the simulated container
//! against it, and the convergence study measures the time-step error against it.

use super::Container;
use glam::{DMat3, DVec3};
use nalgebra::{Complex, DMatrix, DVector};

fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

/// Mass, stiffness and damping of small motions about the static equilibrium, coordinates
/// (x, y, z, rx, ry, rz) of the CG. Stiffness: springs `sum k J^T d d^T J`, J = [I | -[r]x], plus the
/// geometric term of the weight they carry, `sum (F0 . r) I - (F0 r^T + r F0^T)/2` in the rotation block
/// (the second-order stretch of a preloaded spring: what makes a container standing on springs below
/// its CG an inverted pendulum).
pub fn small_motion_matrices(c: &Container, gravity: f64) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let mut m = DMatrix::<f64>::zeros(6, 6);
    for i in 0..3 {
        m[(i, i)] = c.mass;
        for j in 0..3 {
            m[(3 + i, 3 + j)] = c.inertia.col(j)[i];
        }
    }
    let mut k = DMatrix::<f64>::zeros(6, 6);
    let mut cm = DMatrix::<f64>::zeros(6, 6);
    let static_drop = c.mass * gravity / c.vertical_stiffness();
    for s in &c.supports {
        let r = s.point - c.cg;
        let rd = r.cross(s.direction);
        let j = DVector::from_vec(vec![s.direction.x, s.direction.y, s.direction.z, rd.x, rd.y, rd.z]);
        k += &j * j.transpose() * s.stiffness;
        cm += &j * j.transpose() * s.damping;
        // preload at equilibrium: stretch -static_drop d_z along d
        let f0 = s.direction * (s.stiffness * static_drop * s.direction.z);
        let geo = DMat3::from_diagonal(DVec3::splat(f0.dot(r))) - 0.5 * (outer(f0, r) + outer(r, f0));
        for a in 0..3 {
            for b in 0..3 {
                k[(3 + a, 3 + b)] += geo.col(b)[a];
            }
        }
    }
    (m, k, cm)
}

/// Complex amplitude of the drive load at full speed: F = Re[F^ e^(i w t)], each weight at shaft angle
/// w t + its offset (see [`super::EccentricDrive::load`]).
pub fn drive_load(c: &Container) -> Option<DVector<Complex<f64>>> {
    let d = c.drive.as_ref()?;
    let w = d.omega;
    let i = Complex::new(0.0, 1.0);
    let mut f = DVector::from_element(6, Complex::new(0.0, 0.0));
    for wt in &d.weights {
        let e = Complex::from_polar(wt.mass * wt.arm_radius * w * w, wt.angle_offset);
        // force (1, -i, 0) e; moment h (i, 1, 0) e
        f[0] += e;
        f[1] += -i * e;
        f[3] += i * e * wt.height;
        f[4] += e * wt.height;
    }
    Some(f)
}

/// The steady forced response of the empty container at the drive's full speed: complex amplitudes of
/// (x, y, z, rx, ry, rz) about the static equilibrium.
pub fn steady_response(c: &Container, gravity: f64) -> Option<DVector<Complex<f64>>> {
    let w = c.drive.as_ref()?.omega;
    let (m, k, cm) = small_motion_matrices(c, gravity);
    let a = k.map(|x| Complex::new(x, 0.0)) - m.map(|x| Complex::new(w * w * x, 0.0)) + cm.map(|x| Complex::new(0.0, w * x));
    a.lu().solve(&drive_load(c)?)
}

/// The container's coordinates about its static equilibrium (the displacement from the unloaded
/// reference less the static drop of its own weight).
pub fn coords(c: &Container, gravity: f64) -> [f64; 6] {
    let (d, r) = c.displacement();
    let eq = c.mass * gravity / c.vertical_stiffness();
    [d.x, d.y, d.z + eq, r.x, r.y, r.z]
}

/// Puts the container on the steady solution `q` at t = 0 (shaft angle 0), so a run has nothing to wait
/// for: any difference between the simulated and the linear machine shows as a drift away from it.
pub fn start_on(c: &mut Container, q: &DVector<Complex<f64>>) {
    let Some(w) = c.drive.as_ref().map(|d| d.omega) else { return };
    let re = |k: usize| q[k].re;
    let rate = |k: usize| (q[k] * Complex::new(0.0, w)).re;
    c.position += DVec3::new(re(0), re(1), re(2));
    c.velocity = DVec3::new(rate(0), rate(1), rate(2));
    c.rotation = glam::DQuat::from_scaled_axis(DVec3::new(re(3), re(4), re(5)));
    c.angular_velocity = DVec3::new(rate(3), rate(4), rate(5));
}
