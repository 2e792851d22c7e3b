//! Optional trajectory export: positions, velocities and forces at a chosen stride, for plots
//! and animations.

use crate::math::Vec3f;
use crate::model::constants::{H, N_LEGS, N_SPHERES};
use crate::model::Design;
use crate::sim::robot::Robot;
use crate::sim::rollout::{rollout_with_metrics, Evaluation};
use crate::sim::Scenario;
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

/// Simulate a design and record every `stride`-th substep (`stride >= 1`).
pub fn record(design: &Design, scenario: &Scenario, stride: usize) -> (Evaluation, Trajectory) {
    let stride = stride.max(1);
    let robot = Robot::<f64>::from_raw(&design.raw);
    let mut frames = Vec::new();
    let (terms, metrics) = rollout_with_metrics(&robot, scenario, |s, q, rec, _| {
        if s % stride == 0 {
            frames.push(Frame {
                substep: s,
                time: s as f64 * H,
                pos: q.pos,
                vel: q.vel,
                actuator_force: rec.actuator.map(|a| a.force),
                contact_force: rec.contact.map(|c| c.force),
            });
        }
    });
    let evaluation = Evaluation::of(&robot, terms, metrics);
    (evaluation, Trajectory { radius: robot.radius, masses: robot.mass, frames })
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
