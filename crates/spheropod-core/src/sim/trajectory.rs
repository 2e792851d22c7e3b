//! Optional trajectory export: positions, velocities and forces at a chosen stride, for plots
//! and animations, in one format for both models ([`crate::sim::batch::Simulator::record`]).

use crate::math::Vec3f;
use crate::model::constants::{N_LEGS, N_SPHERES};
use serde::{Deserialize, Serialize};
use std::io::Write;

/// The state and forces at one substep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// Substep index `s`.
    pub substep: usize,
    /// Time `t_s = s·h`, s.
    pub time: f64,
    /// Positions (body, FL, FR, BL, BR) at the start of the substep, m.
    pub pos: [Vec3f; N_SPHERES],
    /// Velocities, m/s.
    pub vel: [Vec3f; N_SPHERES],
    /// Actuator forces on the legs (FL, FR, BL, BR), N.
    pub actuator_force: [Vec3f; N_LEGS],
    /// Ground contact forces (body, FL, FR, BL, BR), N.
    pub contact_force: [Vec3f; N_SPHERES],
}

/// A recorded trajectory: the robot's radii and masses and its frames.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Radii (body, FL, FR, BL, BR), m.
    pub radius: [f64; N_SPHERES],
    /// Masses (body, FL, FR, BL, BR), kg.
    pub masses: [f64; N_SPHERES],
    /// Frames every `stride` substeps.
    pub frames: Vec<Frame>,
}

impl Trajectory {
    /// Write the frames as CSV, one row per frame, with a header naming every column.
    pub fn write_csv<W: Write>(&self, mut out: W) -> std::io::Result<()> {
        let spheres = ["body", "FL", "FR", "BL", "BR"];
        let mut header = vec!["substep".to_string(), "time".to_string()];
        for (what, names) in [("pos", &spheres[..]), ("vel", &spheres[..]), ("actuator", &spheres[1..]), ("contact", &spheres[..])] {
            for n in names {
                for c in ["x", "y", "z"] {
                    header.push(format!("{what}_{n}_{c}"));
                }
            }
        }
        writeln!(out, "{}", header.join(","))?;
        for f in &self.frames {
            let mut row = vec![f.substep.to_string(), format!("{}", f.time)];
            let groups: [&[Vec3f]; 4] = [&f.pos, &f.vel, &f.actuator_force, &f.contact_force];
            for g in groups {
                for v in g {
                    row.push(format!("{}", v.x));
                    row.push(format!("{}", v.y));
                    row.push(format!("{}", v.z));
                }
            }
            writeln!(out, "{}", row.join(","))?;
        }
        Ok(())
    }
}
