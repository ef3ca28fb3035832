//! Free workpieces: parts that are rigid bodies of their own (6-DOF), tumbling in the media.
//!
//! A free part is a mesh wall whose frame is the part's body frame (origin at its centre of mass, axes the
//! mesh file's), placed each step at the body's pose. The media touch it as any mesh wall (so its surface
//! is accounted the same way) and their reaction on that wall, force and moment about the centre of mass,
//! loads the body. The part touches the other walls (the bowl, planes, meshes) at its vertices, each
//! rounded to `corner_radius`: Hertz normal force with the restitution damping of docs/physics.md for the pair
//! (R* = the corner radius, m* = the part's mass), and Coulomb friction regularised below a slip speed of
//! [`SLIP_REGULARISATION`] (F_t = -mu F_n v_t / max(|v_t|, v_reg): full Coulomb friction when it slides,
//! no history to keep). Those contacts act back on the walls they touch (a carried wall passes them on to
//! the container). Integrated with the media and the container, by the same velocity-Verlet half kicks
//! and drift; Euler's equations with the full inertia tensor turned into the world, unit quaternion.

use crate::contact::material::PairTable;
use crate::geometry::{ContactBuf, WallShape};
use crate::world::Wall;
use glam::{DMat3, DQuat, DVec3};

/// Slip speed below which the part's wall friction is viscous rather than Coulomb [m/s].
pub const SLIP_REGULARISATION: f64 = 1e-3;

/// The most free parts a scene may have (they are stepped one by one, each against every wall).
pub const MAX_FREE_PARTS: usize = 16;

/// Where a part waits to be dropped in (`placement = "after_settle"`): its wall this far above the bowl
/// frame's origin [m], out of every sphere's reach, still (the runner drops them in after the settle).
pub const PARKED_HEIGHT: f64 = 1e4;

/// A free part's rigid-body state.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FreeBody {
    /// The wall that is its surface.
    pub wall: usize,
    /// [kg]
    pub mass: f64,
    /// Inertia about the centre of mass, body axes [kg m^2].
    pub inertia: DMat3,
    /// Centre of mass [m], orientation (world from body), velocity [m/s], angular velocity [rad/s].
    pub position: DVec3,
    pub rotation: DQuat,
    pub velocity: DVec3,
    pub angular_velocity: DVec3,
    /// Total force and moment about the centre of mass at the last evaluation [N], [N m].
    pub force: DVec3,
    pub torque: DVec3,
    /// The part of `force` from its corners' contacts with the walls [N].
    pub wall_contact_force: DVec3,
    /// Rounding of the part's corners where they touch a wall [m].
    pub corner_radius: f64,
    pub material: u16,
    /// Waiting out of reach until the settle ends (then dropped in at its pose).
    #[serde(default)]
    pub parked: bool,
}

impl FreeBody {
    fn inertia_world(&self) -> DMat3 {
        crate::integrate::rigid::inertia_world(self.inertia, self.rotation)
    }

    /// Half kick (the container's, [`crate::integrate::rigid::kick`]).
    pub fn kick(&mut self, h: f64) {
        if self.parked {
            return;
        }
        crate::integrate::rigid::kick(&mut self.velocity, &mut self.angular_velocity, self.force, self.torque, self.mass, self.inertia, self.rotation, h);
    }

    /// Drift ([`crate::integrate::rigid::drift`]).
    pub fn drift(&mut self, dt: f64) {
        if self.parked {
            return;
        }
        crate::integrate::rigid::drift(&mut self.position, &mut self.rotation, self.velocity, self.angular_velocity, dt);
    }

    /// Puts its wall at the body's pose.
    pub fn place(&self, wall: &mut Wall) {
        let s = &mut wall.state;
        s.rotation = self.rotation;
        s.translation = if self.parked { DVec3::new(0.0, 0.0, PARKED_HEIGHT) } else { self.position };
        s.velocity = self.velocity;
        s.angular_velocity = self.angular_velocity;
    }

    pub fn kinetic_energy(&self) -> f64 {
        0.5 * self.mass * self.velocity.length_squared() + 0.5 * self.angular_velocity.dot(self.inertia_world() * self.angular_velocity)
    }

    /// Linear momentum [kg m/s] and angular momentum about the world origin [kg m^2/s].
    pub fn momenta(&self) -> (DVec3, DVec3) {
        let p = self.velocity * self.mass;
        (p, self.position.cross(p) + self.inertia_world() * self.angular_velocity)
    }
}

/// The forces on every free body now: gravity, the media's reaction on its wall (already in the wall's
/// state), and its corners' contacts with the other walls, whose reactions are added to those walls'.
pub fn evaluate(bodies: &mut [FreeBody], walls: &mut [Wall], gravity: DVec3, pairs: &PairTable) {
    let mut buf = ContactBuf::default();
    // the walls that are free parts' (a part's corners touch only the others); few, so looked up in place
    let part_walls: [usize; MAX_FREE_PARTS] = std::array::from_fn(|k| bodies.get(k).map_or(usize::MAX, |b| b.wall));
    for body in bodies.iter_mut().filter(|b| !b.parked) {
        let own = &walls[body.wall];
        let mut force = gravity * body.mass + own.state.reaction_force;
        let mut torque = own.state.reaction_torque;
        let WallShape::Mesh(mesh) = &own.shape else { continue };
        let (mesh, material) = (mesh.clone(), own.material);
        let mut contact_force = DVec3::ZERO;
        for w in (0..walls.len()).filter(|w| !part_walls.contains(w)) {
            let wall = &walls[w];
            let pair = pairs.get(material, wall.material);
            let to_local = wall.state.rotation.inverse();
            let (mut f_wall, mut m_wall) = (DVec3::ZERO, DVec3::ZERO);
            for &v in &mesh.vertices {
                let arm = body.rotation * v;
                let corner = body.position + arm;
                buf.clear();
                wall.shape.contacts(to_local * (corner - wall.state.translation), body.corner_radius, &mut buf);
                for c in buf.as_slice() {
                    let n = wall.state.rotation * c.normal;
                    let point = wall.state.translation + wall.state.rotation * c.point;
                    let v_rel = body.velocity + body.angular_velocity.cross(arm) - wall.velocity_at(point);
                    let f = corner_force(pair, c.overlap, body.corner_radius, body.mass, n, v_rel);
                    // the force acts at the contact point on the wall (where the corner touches it)
                    force += f;
                    torque += (point - body.position).cross(f);
                    contact_force += f;
                    f_wall -= f;
                    m_wall -= (point - wall.state.translation).cross(f);
                }
            }
            let s = &mut walls[w].state;
            s.reaction_force += f_wall;
            s.reaction_torque += m_wall;
        }
        body.force = force;
        body.torque = torque;
        body.wall_contact_force = contact_force;
    }
}

/// The force on a corner of radius `r` (mass `m` behind it) pressed `overlap` into a wall along `n`, moving
/// at `v_rel` against it: Hertz with restitution damping, clamped at 0, and regularised Coulomb friction.
fn corner_force(pair: &crate::contact::material::PairParams, overlap: f64, r: f64, m: f64, n: DVec3, v_rel: DVec3) -> DVec3 {
    let root = (r * overlap).sqrt();
    let elastic = 4.0 / 3.0 * pair.e_star * root * overlap;
    let stiffness = 2.0 * pair.e_star * root;
    let gamma = -2.0 * (5.0f64 / 6.0).sqrt() * pair.beta * (stiffness * m).sqrt();
    let v_n = v_rel.dot(n);
    let f_n = (elastic - gamma * v_n).max(0.0);
    let v_t = v_rel - n * v_n;
    let slip = v_t.length();
    n * f_n - v_t * (pair.friction * f_n / slip.max(SLIP_REGULARISATION))
}
