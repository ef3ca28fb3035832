//! The eccentric-weight drive: a shaft on the container's axis turning at omega (optionally ramped up
//! from rest), carrying a top and a bottom weight at arm radius r and heights h above the CG (body z).
//! A weight at shaft angle psi + offset is at `R (r cos, r sin, h)` from the CG and is accelerated towards
//! the shaft; the force it puts on the container is `m r (omega^2 e_r - alpha e_t)` (centrifugal, and
//! the reaction to the shaft's angular acceleration during the ramp), with a moment `arm x F` about the CG.
//! The weights' own mass is part of the container's ("container with exciter", Table 1).

use glam::{DQuat, DVec3};

#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EccentricWeight {
    /// [kg]
    pub mass: f64,
    /// Arm radius [m].
    pub arm_radius: f64,
    /// Height above the CG along the shaft [m] (negative: below).
    pub height: f64,
    /// Angle ahead of the shaft's reference [rad] (0 for the top weight, the phase angle for the bottom).
    pub angle_offset: f64,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EccentricDrive {
    /// Final shaft speed [rad/s].
    pub omega: f64,
    /// Linear ramp from rest to omega [s]; 0: starts at full speed.
    pub ramp_time: f64,
    pub weights: Vec<EccentricWeight>,
    /// When the shaft started [s].
    pub start_time: f64,
}

impl EccentricDrive {
    /// Shaft angle [rad], speed [rad/s] and angular acceleration [rad/s^2] at time t.
    pub fn shaft(&self, t: f64) -> (f64, f64, f64) {
        let s = (t - self.start_time).max(0.0);
        if self.ramp_time > 0.0 && s < self.ramp_time {
            let a = self.omega / self.ramp_time;
            (0.5 * a * s * s, a * s, a)
        } else if self.ramp_time > 0.0 {
            let r = self.ramp_time;
            (0.5 * self.omega * r + self.omega * (s - r), self.omega, 0.0)
        } else {
            (self.omega * s, self.omega, 0.0)
        }
    }

    /// Changes the shaft speed at time t without a jump of the shaft angle (a live change in the app): the
    /// shaft goes on at the new speed from its present angle, with no ramp.
    pub fn set_speed(&mut self, t: f64, omega: f64) {
        let (psi, _, _) = self.shaft(t);
        let psi = psi.rem_euclid(std::f64::consts::TAU);
        self.omega = omega;
        self.ramp_time = 0.0;
        self.start_time = if omega > 0.0 { t - psi / omega } else { t };
    }

    /// The angle by which the bottom weight leads the top one [rad] (the paper's phase angle), when the
    /// drive has the two weights of the paper's machine.
    pub fn phase(&self) -> Option<f64> {
        match self.weights.as_slice() {
            [top, bottom] => Some(bottom.angle_offset - top.angle_offset),
            _ => None,
        }
    }

    /// Sets the bottom weight's lead over the top one [rad].
    pub fn set_phase(&mut self, phase: f64) {
        if let [top, bottom] = self.weights.as_mut_slice() {
            bottom.angle_offset = top.angle_offset + phase;
        }
    }

    /// Force on the container [N] and its moment about the CG [N m], world frame.
    pub fn load(&self, t: f64, rotation: DQuat) -> (DVec3, DVec3) {
        let (psi, w, alpha) = self.shaft(t);
        let mut f = DVec3::ZERO;
        let mut m = DVec3::ZERO;
        for wt in &self.weights {
            let (s, c) = (psi + wt.angle_offset).sin_cos();
            let e_r = rotation * DVec3::new(c, s, 0.0);
            let e_t = rotation * DVec3::new(-s, c, 0.0);
            let fw = (e_r * (w * w) - e_t * alpha) * (wt.mass * wt.arm_radius);
            let arm = rotation * DVec3::new(wt.arm_radius * c, wt.arm_radius * s, wt.height);
            f += fw;
            m += arm.cross(fw);
        }
        (f, m)
    }
}
