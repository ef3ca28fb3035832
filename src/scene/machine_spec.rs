//! Validation of the `[container]` and `[drive]` tables into a [`Machine`].

use super::raw::{RawContainer, RawDrive};
use super::{finite, non_negative, positive, vec3};
use crate::error::{Error, Result};
use crate::machine::{Container, EccentricDrive, EccentricWeight, Machine, PrescribedMotion, Support};
use glam::{DMat3, DQuat, DVec3};

pub fn build(container: Option<&RawContainer>, drive: Option<&RawDrive>, carried: Vec<usize>, gravity: DVec3) -> Result<Machine> {
    let Some(c) = container else {
        if drive.is_some() {
            return Err(Error::invalid(
                "drive",
                "[drive]",
                "a drive needs a container to shake",
                "add a [container] table with mode = \"dynamic\", or remove [drive]",
            ));
        }
        return Ok(Machine::Fixed);
    };
    let needs_walls = || Error::invalid("walls", "(none on the container)", "the container carries no wall", "set on_container = true on the bowl wall");
    match c.mode.as_str() {
        "fixed" => Ok(Machine::Fixed),
        "prescribed" => {
            let p = c.prescribed.as_ref().ok_or_else(|| {
                Error::invalid(
                    "container.prescribed",
                    "(missing)",
                    "mode = \"prescribed\" needs the motion",
                    "add [container.prescribed] with amplitude, omega, tilt_deg, tilt_lag_deg, pivot_z",
                )
            })?;
            if carried.is_empty() {
                return Err(needs_walls());
            }
            if drive.is_some() {
                return Err(Error::invalid(
                    "drive",
                    "[drive]",
                    "a prescribed container is not driven by weights",
                    "remove [drive], or use container.mode = \"dynamic\"",
                ));
            }
            let motion = PrescribedMotion {
                amplitude: non_negative("container.prescribed.amplitude", p.amplitude, "a radius in m, e.g. 0.0013")?,
                omega: finite("container.prescribed.omega", p.omega)?,
                tilt: finite("container.prescribed.tilt_deg", p.tilt_deg)?.to_radians(),
                tilt_lag: finite("container.prescribed.tilt_lag_deg", p.tilt_lag_deg)?.to_radians(),
                pivot_z: finite("container.prescribed.pivot_z", p.pivot_z)?,
                start_time: 0.0,
                ramp_time: 0.0,
            };
            // a few shaft periods: slow against the media's response time (a fraction of a period)
            let default_ramp = if motion.omega != 0.0 { 3.0 * std::f64::consts::TAU / motion.omega.abs() } else { 0.0 };
            let motion = PrescribedMotion {
                ramp_time: non_negative("container.prescribed.ramp_time", p.ramp_time.unwrap_or(default_ramp), "a time in s, or 0 for no ramp")?,
                ..motion
            };
            if motion.tilt.abs() > 0.2 {
                return Err(Error::invalid(
                    "container.prescribed.tilt_deg",
                    p.tilt_deg,
                    "the tilt model is first order in the angle",
                    "use a small tilt (a few degrees at most)",
                ));
            }
            Ok(Machine::Prescribed { motion, carried, rest: Vec::new(), running: false })
        }
        "dynamic" => {
            if carried.is_empty() {
                return Err(needs_walls());
            }
            let mass = positive(
                "container.mass",
                c.mass.ok_or_else(|| {
                    Error::invalid(
                        "container.mass",
                        "(missing)",
                        "a dynamic container needs its mass",
                        "set container.mass in kg (Table 1: 564.5 N / 9.81 = 57.54 kg)",
                    )
                })?,
                "a mass in kg",
            )?;
            let inertia = match (c.inertia, c.inertia_diagonal) {
                (Some(m), None) => {
                    let t = DMat3::from_cols_array_2d(&m).transpose();
                    for (i, row) in m.iter().enumerate() {
                        for (j, x) in row.iter().enumerate() {
                            finite(&format!("container.inertia[{i}][{j}]"), *x)?;
                        }
                    }
                    if (t - t.transpose()).abs().to_cols_array().iter().any(|x| *x > 1e-12 * t.abs().to_cols_array().iter().cloned().fold(0.0, f64::max)) {
                        return Err(Error::invalid("container.inertia", format!("{m:?}"), "an inertia tensor is symmetric", "give a symmetric matrix"));
                    }
                    t
                }
                (None, Some(d)) => {
                    for (i, x) in d.iter().enumerate() {
                        positive(&format!("container.inertia_diagonal[{i}]"), *x, "a principal moment of inertia in kg m^2")?;
                    }
                    DMat3::from_diagonal(DVec3::from_array(d))
                }
                _ => {
                    return Err(Error::invalid(
                        "container.inertia",
                        "(inertia, inertia_diagonal)",
                        "give exactly one of the full tensor and the principal values",
                        "set container.inertia_diagonal = [Ixx, Iyy, Izz] in kg m^2",
                    ));
                }
            };
            // positive definite: the principal moments obey the triangle inequality too, but positivity of
            // the leading minors is what the integrator needs
            let (a, b) = (inertia.x_axis.x, inertia.x_axis.x * inertia.y_axis.y - inertia.y_axis.x * inertia.x_axis.y);
            if a <= 0.0 || b <= 0.0 || inertia.determinant() <= 0.0 {
                return Err(Error::invalid(
                    "container.inertia",
                    format!("{inertia:?}"),
                    "the inertia tensor is not positive definite",
                    "check the values (kg m^2)",
                ));
            }
            let cg = vec3("container.centre_of_gravity", c.centre_of_gravity.unwrap_or([0.0; 3]))?;
            let mut supports = Vec::new();
            for (k, s) in c.supports.iter().enumerate() {
                let key = |f: &str| format!("container.supports[{k}].{f}");
                let d = vec3(&key("direction"), s.direction)?;
                if d.length() < 1e-12 {
                    return Err(Error::invalid(key("direction"), format!("{:?}", s.direction), "zero direction", "give the spring's axis, e.g. [0, 0, 1]"));
                }
                let point = vec3(&key("point"), s.point)?;
                supports.push(Support {
                    point,
                    direction: d.normalize(),
                    stiffness: non_negative(&key("stiffness"), s.stiffness, "a stiffness in N/m")?,
                    damping: non_negative(&key("damping"), s.damping, "a damping coefficient in N s/m")?,
                    rest_world: point,
                });
            }
            for (k, r) in c.support_rings.iter().enumerate() {
                let key = |f: &str| format!("container.support_rings[{k}].{f}");
                if r.count == 0 || r.count > 1000 {
                    return Err(Error::invalid(key("count"), r.count, "a ring has 1 to 1000 supports", "use e.g. count = 4"));
                }
                let radius = non_negative(&key("radius"), r.radius, "a radius in m")?;
                let z = finite(&key("z"), r.z)?;
                let k_s = non_negative(&key("stiffness"), r.stiffness, "a stiffness in N/m")?;
                let c_s = non_negative(&key("damping"), r.damping, "a damping coefficient in N s/m")?;
                let a0 = finite(&key("angle_deg"), r.angle_deg)?.to_radians();
                for i in 0..r.count {
                    let a = a0 + std::f64::consts::TAU * i as f64 / r.count as f64;
                    let (s, co) = a.sin_cos();
                    let point = DVec3::new(radius * co, radius * s, z);
                    let dirs: Vec<DVec3> = match r.kind.as_str() {
                        "vertical" => vec![DVec3::Z],
                        "horizontal" => vec![DVec3::new(co, s, 0.0), DVec3::new(-s, co, 0.0)],
                        other => return Err(Error::invalid(key("kind"), format!("\"{other}\""), "unknown support kind", "use \"vertical\" or \"horizontal\"")),
                    };
                    for d in dirs {
                        supports.push(Support { point, direction: d, stiffness: k_s, damping: c_s, rest_world: point });
                    }
                }
            }
            if supports.iter().map(|s| s.stiffness * s.direction.z.powi(2)).sum::<f64>() <= 0.0 {
                return Err(Error::invalid(
                    "container.supports",
                    "[]",
                    "nothing holds the container up (no vertical stiffness)",
                    "add [[container.support_rings]] with kind = \"vertical\"",
                ));
            }
            let drive = match drive {
                None => None,
                Some(d) => {
                    let phase = finite("drive.phase_deg", d.phase_deg)?.to_radians();
                    let arm = positive("drive.arm_radius", d.arm_radius, "the weights' arm radius in m (Table 1: 0.050)")?;
                    Some(EccentricDrive {
                        omega: positive("drive.omega", d.omega, "a shaft speed in rad/s (Table 1: 146.9)")?,
                        ramp_time: non_negative("drive.ramp_time", d.ramp_time, "a ramp time in s")?,
                        weights: vec![
                            EccentricWeight {
                                mass: non_negative("drive.top_mass", d.top_mass, "a mass in kg")?,
                                arm_radius: arm,
                                height: finite("drive.top_height", d.top_height)?,
                                angle_offset: 0.0,
                            },
                            EccentricWeight {
                                mass: non_negative("drive.bottom_mass", d.bottom_mass, "a mass in kg")?,
                                arm_radius: arm,
                                height: finite("drive.bottom_height", d.bottom_height)?,
                                angle_offset: phase,
                            },
                        ],
                        start_time: 0.0,
                    })
                }
            };
            let mut container = Container {
                mass,
                inertia,
                cg,
                position: cg,
                rotation: DQuat::IDENTITY,
                velocity: DVec3::ZERO,
                angular_velocity: DVec3::ZERO,
                reference_position: cg,
                supports,
                drive,
                drive_on: false,
                force: DVec3::ZERO,
                torque: DVec3::ZERO,
                drive_work: 0.0,
                damper_work: 0.0,
                last_loads: [DVec3::ZERO; 3],
            };
            container.settle_statically(gravity, 0.0);
            Ok(Machine::Dynamic { container: Box::new(container), carried })
        }
        other => Err(Error::invalid("container.mode", format!("\"{other}\""), "unknown container mode", "use \"dynamic\", \"prescribed\" or \"fixed\"")),
    }
}
