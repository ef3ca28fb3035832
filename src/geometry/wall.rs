//! A placed wall: a shape in its own frame, its material, its pose and motion, and the media's reaction on it.

use super::WallShape;
use glam::{DQuat, DVec3};

/// Prescribed motion of a wall (as LIGGGHTS' `fix move/mesh wiggle`): the wall's origin is displaced by
/// `amplitude sin(omega t + phase)`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum WallMotion {
    Fixed,
    Sine {
        amplitude: DVec3,
        /// [rad/s]
        omega: f64,
        /// [rad]
        phase: f64,
    },
}

/// Where a wall is and how it moves: everything about a wall but its shape and material (what a checkpoint
/// keeps; the shape comes from the scene).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WallState {
    /// Rotation of the wall frame into the world.
    pub rotation: DQuat,
    /// Position of the wall frame's origin in the world [m].
    pub translation: DVec3,
    /// Velocity of the wall frame's origin [m/s].
    pub velocity: DVec3,
    /// Angular velocity of the wall [rad/s], world frame.
    pub angular_velocity: DVec3,
    /// Rest pose, from which a prescribed motion is measured.
    pub rest_translation: DVec3,
    pub motion: WallMotion,
    /// Force the particles put on the wall during the last step [N] (world frame).
    pub reaction_force: DVec3,
    /// Their moment about the wall frame's origin [N m].
    pub reaction_torque: DVec3,
}

/// A wall: a shape in its own frame, placed in the world by a pose its owner sets each step.
#[derive(Debug, Clone)]
pub struct Wall {
    pub shape: WallShape,
    pub material: u16,
    pub state: WallState,
    /// What the user calls it (a workpiece's `name`, else `walls[K]`), and what it is (`plane`, `bowl`,
    /// `mesh`, `box_mesh`, `workpiece`): the surface accounts' names.
    pub name: String,
    pub kind: &'static str,
}

impl Wall {
    /// Its cells in the surface accounts ([`crate::surface`]): a mesh's triangles, an analytic wall's one.
    pub fn accounted_cells(&self) -> usize {
        match &self.shape {
            WallShape::Mesh(m) => m.triangles.len(),
            _ => 1,
        }
    }

    pub fn new(shape: WallShape, material: u16) -> Self {
        let kind = shape.kind();
        Wall {
            shape,
            material,
            name: String::new(),
            kind,
            state: WallState {
                rotation: DQuat::IDENTITY,
                translation: DVec3::ZERO,
                velocity: DVec3::ZERO,
                angular_velocity: DVec3::ZERO,
                rest_translation: DVec3::ZERO,
                motion: WallMotion::Fixed,
                reaction_force: DVec3::ZERO,
                reaction_torque: DVec3::ZERO,
            },
        }
    }

    /// How far a point [m] (world frame) lies inside the space this wall holds the media in: positive
    /// inside, negative outside. `None` for a wall that bounds no such space on its own (a mesh from an
    /// STL, a workpiece). The space of a plane is its front half-space, of a bowl the trough (open
    /// upward), of a `box_mesh` its box (open at the top).
    pub fn container_depth(&self, p: DVec3) -> Option<f64> {
        let local = self.state.rotation.inverse() * (p - self.state.translation);
        match &self.shape {
            WallShape::Plane(w) => Some((local - w.point).dot(w.normal)),
            WallShape::Bowl(b) => Some(b.signed_distance(local).0),
            WallShape::Mesh(m) if self.kind == "box_mesh" => {
                let (lo, hi) = m.bounds();
                Some((local.x - lo.x).min(hi.x - local.x).min(local.y - lo.y).min(hi.y - local.y).min(local.z - lo.z))
            }
            WallShape::Mesh(_) => None,
        }
    }

    /// Half the narrowest width of the space this wall holds the media in [m] (a sphere must be smaller):
    /// a bowl's trough, a `box_mesh`'s box across; `None` for a wall without a bounded width.
    pub fn container_half_width(&self) -> Option<f64> {
        match &self.shape {
            WallShape::Bowl(b) => Some(b.half_width()),
            WallShape::Mesh(m) if self.kind == "box_mesh" => {
                let (lo, hi) = m.bounds();
                Some(0.5 * (hi.x - lo.x).min(hi.y - lo.y))
            }
            _ => None,
        }
    }

    /// Sets pose and velocity from the prescribed motion at time `t`.
    pub fn apply_motion(&mut self, t: f64) {
        let s = &mut self.state;
        if let WallMotion::Sine { amplitude, omega, phase } = s.motion {
            let arg = omega * t + phase;
            s.translation = s.rest_translation + amplitude * arg.sin();
            s.velocity = amplitude * (omega * arg.cos());
        }
    }

    /// Velocity of the wall material at a world point.
    #[inline]
    pub fn velocity_at(&self, world_point: DVec3) -> DVec3 {
        self.state.velocity + self.state.angular_velocity.cross(world_point - self.state.translation)
    }
}
