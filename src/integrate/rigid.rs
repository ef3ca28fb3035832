//! A rigid body's half kick and drift (the container and the free parts): Euler's equations with the full
//! inertia tensor turned into the world, `I_w = R I R^T`, the gyroscopic term explicit, and the orientation
//! moved by the exponential map (unit quaternion, renormalised).

use glam::{DMat3, DQuat, DVec3};

/// The inertia tensor in world axes from its body-axes form and the orientation (world from body).
pub fn inertia_world(inertia: DMat3, rotation: DQuat) -> DMat3 {
    let r = DMat3::from_quat(rotation);
    r * inertia * r.transpose()
}

/// `v += F/m h`, `w += I_w^-1 (T - w x I_w w) h`.
#[allow(clippy::too_many_arguments)]
pub fn kick(velocity: &mut DVec3, angular_velocity: &mut DVec3, force: DVec3, torque: DVec3, mass: f64, inertia: DMat3, rotation: DQuat, h: f64) {
    *velocity += force * (h / mass);
    let iw = inertia_world(inertia, rotation);
    let gyro = angular_velocity.cross(iw * *angular_velocity);
    *angular_velocity += iw.inverse() * (torque - gyro) * h;
}

/// `x += dt v`, `q = exp(w dt) q`.
pub fn drift(position: &mut DVec3, rotation: &mut DQuat, velocity: DVec3, angular_velocity: DVec3, dt: f64) {
    *position += velocity * dt;
    *rotation = (DQuat::from_scaled_axis(angular_velocity * dt) * *rotation).normalize();
}
