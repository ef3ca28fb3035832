//! A linear spring-damper support between the container and the ground: stiffness and damping along a
//! fixed world direction, acting at a body-frame attachment point. Its force is
//! `-(k (p - p_rest) . d + c v_p . d) d`, with `p_rest` the attachment's position with the container at its
//! reference (unloaded) pose. Linear in the attachment's displacement, so the small-motion stiffness
//! matrix is `K = sum k J^T d d^T J` with `J = [I, -[r]x]` (r from CG to attachment); the weight carried by
//! the springs adds the geometric term of a preloaded support (tested in tests/machine.rs).

use glam::DVec3;

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Support {
    /// Attachment point, body (bowl) frame [m].
    pub point: DVec3,
    /// Unit direction in the world.
    pub direction: DVec3,
    /// [N/m]
    pub stiffness: f64,
    /// [N s/m]
    pub damping: f64,
    /// Attachment position at the reference pose [m].
    pub rest_world: DVec3,
}
