//! The operating point: the conditions a user turns (the app's sliders, a study's cases), as typed values
//! written into a scene's schema ([`super::Scene::with_operating_point`]).

use super::Scene;
use super::raw::{RawPair, RawScene, RawWall};
use crate::error::{Error, Result};

/// The operating conditions of a run. SI units; the phase angle in degrees as in the preset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatingPoint {
    /// Lead of the bottom weight over the top one [deg] (paper Table 1: 67); `None` without a drive.
    pub phase_deg: Option<f64>,
    /// Shaft speed (or a prescribed motion's angular frequency) [rad/s]; `None` without either.
    pub omega: Option<f64>,
    /// Young's modulus of every material [Pa] (the presets use one modulus so the wall does not set dt).
    pub young_modulus: f64,
    /// Media-media friction coefficient.
    pub friction_media: f64,
    /// Media-wall friction coefficient (paper: 0.35).
    pub friction_wall: f64,
    /// Coefficient of restitution of every pair.
    pub restitution: f64,
}

/// The media's material: the fill's, else the first particle's, else the first.
fn media_material(scene: &Scene) -> u16 {
    scene.fill.map(|f| f.material).or_else(|| scene.particles.first().map(|p| p.material)).unwrap_or(0)
}

impl OperatingPoint {
    /// The operating point a scene runs at.
    pub fn of(scene: &Scene) -> Self {
        let media = media_material(scene);
        let wall = scene.walls.first().map(|w| w.material).unwrap_or(media);
        let mm = scene.pairs.get(media, media);
        OperatingPoint {
            phase_deg: scene.machine.phase().map(f64::to_degrees),
            omega: scene.machine.omega(),
            young_modulus: scene.materials[media as usize].young_modulus,
            friction_media: mm.friction,
            friction_wall: scene.pairs.get(media, wall).friction,
            restitution: mm.restitution,
        }
    }

    /// Writes the values into a scene's schema: the drive's phase and speed (or the prescribed motion's
    /// frequency), every material's modulus and restitution, the media's friction, and a material pair
    /// for the media and each wall material (added where the scene has none), so that the wall friction
    /// is the media-wall pairs' alone.
    pub fn apply(&self, raw: &mut RawScene) -> Result<()> {
        let no_drive = |key: &str| Error::invalid(key, "(operating point)", "this scene has no [drive]", "pick a scene with a drive, or keep its value");
        if let Some(p) = self.phase_deg {
            raw.drive.as_mut().ok_or_else(|| no_drive("drive.phase_deg"))?.phase_deg = p;
        }
        if let Some(w) = self.omega {
            match (raw.drive.as_mut(), raw.container.as_mut().and_then(|c| c.prescribed.as_mut())) {
                (Some(d), _) => d.omega = w,
                (None, Some(p)) => p.omega = w,
                (None, None) => return Err(no_drive("drive.omega")),
            }
        }
        let media = raw
            .fill
            .as_ref()
            .map(|f| f.material.clone())
            .or_else(|| raw.particles.first().map(|p| p.material.clone()))
            .or_else(|| raw.materials.first().map(|m| m.name.clone()))
            .ok_or_else(|| Error::invalid("materials", "(operating point)", "no material to change", "give the scene a [[materials]] entry"))?;
        for m in &mut raw.materials {
            m.young_modulus = self.young_modulus;
            m.restitution = self.restitution;
            if m.name == media {
                m.friction = self.friction_media;
            }
        }
        for p in &mut raw.material_pairs {
            p.restitution = Some(self.restitution);
            if p.a == media && p.b == media {
                p.friction = Some(self.friction_media);
            }
        }
        // the container's walls (a part keeps its own pairs)
        let mut wall_materials: Vec<String> = raw.walls.iter().map(wall_material).map(str::to_string).collect();
        wall_materials.sort();
        wall_materials.dedup();
        for w in wall_materials.into_iter().filter(|w| *w != media) {
            let of_media_and_wall = |p: &&mut RawPair| (p.a == media && p.b == w) || (p.a == w && p.b == media);
            match raw.material_pairs.iter_mut().find(of_media_and_wall) {
                Some(p) => p.friction = Some(self.friction_wall),
                None => raw.material_pairs.push(RawPair {
                    a: media.clone(),
                    b: w,
                    restitution: Some(self.restitution),
                    friction: Some(self.friction_wall),
                    rolling_friction: None,
                }),
            }
        }
        Ok(())
    }
}

fn wall_material(w: &RawWall) -> &str {
    match w {
        RawWall::Plane { material, .. } | RawWall::Bowl { material, .. } | RawWall::Mesh { material, .. } | RawWall::BoxMesh { material, .. } => material,
    }
}
