//! How a rigid robot keeps its footing over a rollout, shared by the posture examples: its
//! climb, how far its body tilts and when it first tips past 60°, and the shares of substeps
//! with the body on the ground and of loaded-foot substeps in which the foot slips (faster
//! than `10·v_eps`).

use spheropod::sim::rigid::{rollout_with, upright, RigidRobot, RigidState, RigidWorld, FRICTION_SPEED};

/// What one rollout showed (each example including this module reads the fields it prints).
#[allow(dead_code)]
pub struct Footing {
    /// Net uphill displacement `d_x`, m.
    pub d_x: f64,
    /// Largest `1 - R_zz`.
    pub tilt_max: f64,
    /// When `1 - R_zz` first passed 0.5 (60°), s.
    pub tipped_at: Option<f64>,
    /// Share of substeps with the body on the ground.
    pub body_on_ground: f64,
    /// Share of loaded-foot substeps with the foot slipping.
    pub loaded_slipping: f64,
}

/// Roll `theta` out for `substeps` in `world` (its mass budget, gains and controller).
pub fn footing(theta: &[f64; 11], world: &RigidWorld, substeps: usize) -> Footing {
    let robot = RigidRobot::<f64>::in_world(theta, world);
    let (mut loaded, mut slipping, mut body) = (0usize, 0usize, 0usize);
    let (mut tilt_max, mut tipped_at) = (0.0f64, None);
    let t = rollout_with(&robot, world, RigidState::initial(&robot), substeps, |s, q, rec, next| {
        for j in 1..5 {
            if rec.in_contact[j] {
                loaded += 1;
                let v = q.vel[j];
                slipping += ((v.x * v.x + v.y * v.y).sqrt() > 10.0 * FRICTION_SPEED) as usize;
            }
        }
        body += rec.in_contact[0] as usize;
        let tilt = 1.0 - upright(&next.quat);
        tilt_max = tilt_max.max(tilt);
        if tipped_at.is_none() && tilt > 0.5 {
            tipped_at = Some(s as f64 * spheropod::model::constants::H);
        }
    });
    let share = |k: usize, of: usize| if of == 0 { 0.0 } else { k as f64 / of as f64 };
    Footing { d_x: t.terms.d_x, tilt_max, tipped_at, body_on_ground: share(body, substeps), loaded_slipping: share(slipping, loaded) }
}
