//! A robot's measured state, and Roboschool's observation, reward and failure rules as pure
//! functions of it.

use crate::env::articulation::JointState;
use crate::envs::locomotion::model::{
    CONTROL_DT, ELECTRICITY_COST, FOOT_COLLISION_COST, JOINTS_AT_LIMIT_COST, OBS_CLIP, RobotModel,
    STALL_TORQUE_COST, TARGET_DISTANCE,
};
use crate::seed::Scenario;

/// What a free root adds to the planar part of its state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FreeRootState {
    /// Roll, rad (about x, Roboschool's `body_rpy[0]`).
    pub roll: f32,
    /// Yaw, rad (about z).
    pub yaw: f32,
    /// The root body's linear velocity in the world frame, m/s.
    pub velocity: [f32; 3],
}

/// The measured state of one robot.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotState {
    /// Root joint: `[x, z, pitch]` offsets from the nominal pose and their velocities (a free
    /// root's position, height and pitch, and their rates, read the same way).
    pub root: JointState,
    /// A free root's roll, yaw and world velocity; `None` for a planar root.
    pub free_root: Option<FreeRootState>,
    /// Actuated joint positions, rad.
    pub joint_positions: Vec<f32>,
    /// Actuated joint speeds, rad/s.
    pub joint_speeds: Vec<f32>,
    /// Mean body position in x and y, relative to the instance origin, m.
    pub parts_xy: [f32; 2],
    /// Ground contact of each foot.
    pub feet_contact: Vec<bool>,
    /// Feet touching something other than the ground.
    pub bad_foot_contacts: usize,
    /// A `fail_on_ground` body touches the ground.
    pub forbidden_contact: bool,
}

impl RobotState {
    /// Whether every measured number is finite.
    pub fn is_finite(&self) -> bool {
        self.root
            .position
            .iter()
            .chain(&self.root.velocity)
            .all(|v| v.is_finite())
            && self
                .joint_positions
                .iter()
                .chain(&self.joint_speeds)
                .all(|v| v.is_finite())
            && self.parts_xy.iter().all(|v| v.is_finite())
            && self.free_root.is_none_or(|f| {
                f.roll.is_finite() && f.yaw.is_finite() && f.velocity.iter().all(|v| v.is_finite())
            })
    }
}

/// Joint position scaled to [-1, 1] over its range (Roboschool's `current_relative_position`).
pub fn scaled_position(q: f32, lower: f32, upper: f32) -> f32 {
    let mid = 0.5 * (lower + upper);
    2.0 * (q - mid) / (upper - lower)
}

/// The observation of a robot state, in Roboschool's layout, clipped to +/- 5.
pub fn observation(model: &RobotModel, state: &RobotState) -> Vec<f32> {
    let [_, z, pitch] = state.root.position;
    let [vx, vz, _] = state.root.velocity;
    let angle_to_target = (-state.parts_xy[1]).atan2(TARGET_DISTANCE - state.parts_xy[0]);
    let mut obs = Vec::with_capacity(model.description.observation_dim());
    match &state.free_root {
        None => obs.extend_from_slice(&[
            z,
            angle_to_target.sin(),
            angle_to_target.cos(),
            0.3 * vx,
            0.0,
            0.3 * vz,
            0.0,
            pitch,
        ]),
        // Roboschool's `calc_state` in full: the angle to the target and the velocity in the
        // frame turned by the yaw.
        Some(free) => {
            let angle = angle_to_target - free.yaw;
            let (sin_yaw, cos_yaw) = free.yaw.sin_cos();
            let [wx, wy, wz] = free.velocity;
            obs.extend_from_slice(&[
                z,
                angle.sin(),
                angle.cos(),
                0.3 * (cos_yaw * wx + sin_yaw * wy),
                0.3 * (-sin_yaw * wx + cos_yaw * wy),
                0.3 * wz,
                free.roll,
                pitch,
            ]);
        }
    }
    for (k, joint) in model.actuated.iter().enumerate() {
        obs.push(scaled_position(
            state.joint_positions[k],
            joint.lower,
            joint.upper,
        ));
        obs.push(0.1 * state.joint_speeds[k]);
    }
    obs.extend(
        state
            .feet_contact
            .iter()
            .map(|&c| if c { 1.0 } else { 0.0 }),
    );
    obs.iter_mut()
        .for_each(|v| *v = v.clamp(-OBS_CLIP, OBS_CLIP));
    obs
}

/// Roboschool's potential: minus the distance to the walk target per control period.
pub fn potential(state: &RobotState) -> f32 {
    let dx = TARGET_DISTANCE - state.parts_xy[0];
    let dy = -state.parts_xy[1];
    -(dx * dx + dy * dy).sqrt() / CONTROL_DT
}

/// Whether the state is a failure.
pub fn is_failure(model: &RobotModel, state: &RobotState) -> bool {
    let t = &model.description.termination;
    let z = model.initial_z() + state.root.position[1];
    z <= t.min_torso_z || state.root.position[2].abs() >= t.max_abs_pitch || state.forbidden_contact
}

/// The names of [`reward_terms`]' entries, as Roboschool names them (its `electricity_cost`
/// includes the stall-torque cost).
pub const REWARD_TERM_NAMES: [&str; 5] = [
    "alive",
    "progress",
    "electricity",
    "joints_at_limit",
    "feet_collision",
];

/// The reward terms of one step: `[alive, progress, electricity, joints at limit, feet]`.
pub fn reward_terms(
    model: &RobotModel,
    state: &RobotState,
    action: &[f32],
    previous_potential: f32,
    failed: bool,
) -> [f32; 5] {
    let n = model.actuated.len() as f32;
    let mut electricity = 0.0;
    let mut stall = 0.0;
    let mut at_limit = 0;
    for (k, joint) in model.actuated.iter().enumerate() {
        let a = action[k].clamp(-1.0, 1.0);
        electricity += (a * 0.1 * state.joint_speeds[k]).abs();
        stall += a * a;
        if scaled_position(state.joint_positions[k], joint.lower, joint.upper).abs() > 0.99 {
            at_limit += 1;
        }
    }
    [
        if failed { -1.0 } else { 1.0 },
        potential(state) - previous_potential,
        ELECTRICITY_COST * electricity / n + STALL_TORQUE_COST * stall / n,
        JOINTS_AT_LIMIT_COST * at_limit as f32,
        FOOT_COLLISION_COST * state.bad_foot_contacts as f32,
    ]
}

/// The reset pose of a scenario: per actuated joint, a uniform offset in `±spread` rad clipped
/// to its range where the range is enforced (Roboschool's spread is
/// [`RESET_NOISE`](crate::envs::locomotion::model::RESET_NOISE), 0.1 rad).
pub fn reset_pose(model: &RobotModel, scenario: &mut Scenario, spread: f32) -> Vec<f32> {
    model
        .actuated
        .iter()
        .map(|j| {
            let q = scenario.uniform(-spread, spread);
            if j.limited {
                q.clamp(j.lower, j.upper)
            } else {
                q
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::locomotion::model::RESET_NOISE;
    use crate::envs::locomotion::robot::builtin_robot;

    #[test]
    fn scaled_position_maps_the_range_to_unit_interval() {
        assert_eq!(scaled_position(-1.0, -1.0, 3.0), -1.0);
        assert_eq!(scaled_position(3.0, -1.0, 3.0), 1.0);
        assert_eq!(scaled_position(1.0, -1.0, 3.0), 0.0);
    }

    #[test]
    fn reset_noise_is_seeded_and_within_range() {
        let model = RobotModel::new(builtin_robot("hopper").unwrap());
        let a = reset_pose(&model, &mut Scenario::new(5), RESET_NOISE);
        assert_eq!(a, reset_pose(&model, &mut Scenario::new(5), RESET_NOISE));
        assert_ne!(a, reset_pose(&model, &mut Scenario::new(6), RESET_NOISE));
        for (q, j) in a.iter().zip(&model.actuated) {
            assert!(q.abs() <= RESET_NOISE && *q >= j.lower && *q <= j.upper);
        }
    }

    /// A range the reset pose falls outside of clips it where the range is enforced, and
    /// leaves it where it is not (PyBullet's HalfCheetah's front foot starts past its range).
    #[test]
    fn only_an_enforced_range_clips_the_reset_pose() {
        let mut robot = builtin_robot("hopper").unwrap();
        robot.joints[2].range = [10.0, 45.0];
        // Every draw lies within ±0.1 rad, below the range's 10 degrees (0.1745 rad).
        let seed = 5;
        let clipped = reset_pose(
            &RobotModel::new(robot.clone()),
            &mut Scenario::new(seed),
            0.1,
        );
        assert_eq!(clipped[2], 10f32.to_radians());
        robot.joints[2].limited = false;
        let free = reset_pose(&RobotModel::new(robot), &mut Scenario::new(seed), 0.1);
        assert!(
            free[2] < 10f32.to_radians() && free[2].abs() <= 0.1,
            "{}",
            free[2]
        );
        assert_eq!(clipped[..2], free[..2]);
    }

    /// A free root's first eight entries by hand: yawed a quarter turn to the left, moving
    /// along +x at 1 m/s and up at 0.5, rolled 0.1 and pitched 0.2 rad, at the origin: the
    /// target (along +x) lies a quarter turn to the right, and the forward motion is sideways
    /// to the right in the robot's frame.
    #[test]
    fn a_free_roots_observation_by_hand() {
        let mut robot = builtin_robot("hopper").unwrap();
        robot.root_joint = crate::envs::locomotion::robot::RootJoint::Free;
        let model = RobotModel::new(robot);
        let state = RobotState {
            free_root: Some(FreeRootState {
                roll: 0.1,
                yaw: std::f32::consts::FRAC_PI_2,
                velocity: [1.0, 0.0, 0.5],
            }),
            root: JointState {
                dofs: 3,
                position: [0.0, -0.2, 0.2],
                velocity: [1.0, 0.5, 0.0],
            },
            joint_positions: vec![0.0; 3],
            joint_speeds: vec![0.0; 3],
            parts_xy: [0.0, 0.0],
            feet_contact: vec![false],
            bad_foot_contacts: 0,
            forbidden_contact: false,
        };
        let obs = observation(&model, &state);
        let expected = [-0.2, -1.0, 0.0, 0.0, -0.3, 0.15, 0.1, 0.2];
        for (k, (got, want)) in obs.iter().zip(expected).enumerate() {
            assert!(
                (got - want).abs() < 1e-6,
                "entry {k}: {got}, by hand {want}"
            );
        }
    }

    /// Every index of the Hopper observation against a hand-built state.
    #[test]
    fn hopper_observation_layout_by_hand() {
        let model = RobotModel::new(builtin_robot("hopper").unwrap());
        let state = RobotState {
            free_root: None,
            root: JointState {
                dofs: 3,
                position: [0.4, -0.15, 0.2],
                velocity: [2.0, -1.0, 0.5],
            },
            // thigh and leg ranges [-150, 0] deg, foot [-45, 45] deg.
            joint_positions: vec![-75f32.to_radians(), 0.0, 45f32.to_radians()],
            joint_speeds: vec![3.0, -60.0, 0.0],
            parts_xy: [0.4, 0.0],
            feet_contact: vec![true],
            bad_foot_contacts: 0,
            forbidden_contact: false,
        };
        let obs = observation(&model, &state);
        let expected = [
            -0.15, // z - z0
            0.0,   // sin(angle to target)
            1.0,   // cos(angle to target)
            0.6,   // 0.3 vx
            0.0,   // 0.3 vy
            -0.3,  // 0.3 vz
            0.0,   // roll
            0.2,   // pitch
            0.0,   // thigh at mid-range
            0.3,   // 0.1 * 3
            1.0,   // leg at its upper limit
            -5.0,  // 0.1 * -60 clipped to -5
            1.0,   // foot at its upper limit
            0.0,   // foot speed
            1.0,   // foot contact
        ];
        assert_eq!(obs.len(), 15);
        for (i, (o, e)) in obs.iter().zip(expected).enumerate() {
            assert!((o - e).abs() < 1e-5, "index {i}: {o} vs {e}");
        }
        // Two joints beyond 0.99 of their range: -0.4 of cost; failure flags.
        let terms = reward_terms(&model, &state, &[0.0, 0.0, 0.0], potential(&state), false);
        assert_eq!(terms[0], 1.0);
        assert!(terms[1].abs() < 1e-3);
        assert!((terms[3] + 0.4).abs() < 1e-6);
        assert!(
            !is_failure(&model, &state),
            "z = 1.1 > 0.8 and |pitch| = 0.2 < 1"
        );
    }

    #[test]
    fn failure_thresholds_follow_roboschool() {
        let model = RobotModel::new(builtin_robot("hopper").unwrap());
        let mut state = RobotState {
            free_root: None,
            root: JointState {
                dofs: 3,
                ..JointState::default()
            },
            joint_positions: vec![0.0; 3],
            joint_speeds: vec![0.0; 3],
            parts_xy: [0.0, 0.0],
            feet_contact: vec![false],
            bad_foot_contacts: 0,
            forbidden_contact: false,
        };
        assert!(!is_failure(&model, &state));
        state.root.position[1] = 0.8 - 1.25; // torso z = 0.8
        assert!(is_failure(&model, &state));
        state.root.position[1] = 0.0;
        state.root.position[2] = -1.0;
        assert!(is_failure(&model, &state));
        let cheetah = RobotModel::new(builtin_robot("halfcheetah").unwrap());
        let mut state = RobotState {
            joint_positions: vec![0.0; 6],
            joint_speeds: vec![0.0; 6],
            feet_contact: vec![false; 6],
            ..state
        };
        state.root.position = [0.0, -0.6, 0.0];
        assert!(
            !is_failure(&cheetah, &state),
            "HalfCheetah has no height limit"
        );
        state.forbidden_contact = true;
        assert!(is_failure(&cheetah, &state));
    }

    #[test]
    fn electricity_and_stall_costs_by_hand() {
        let model = RobotModel::new(builtin_robot("hopper").unwrap());
        let state = RobotState {
            free_root: None,
            root: JointState {
                dofs: 3,
                ..JointState::default()
            },
            joint_positions: vec![-0.5, -0.5, 0.0],
            joint_speeds: vec![10.0, -20.0, 0.0],
            parts_xy: [0.0, 0.0],
            feet_contact: vec![false],
            bad_foot_contacts: 1,
            forbidden_contact: false,
        };
        let a = [0.5, 1.0, -1.0];
        let terms = reward_terms(&model, &state, &a, potential(&state) - 0.5, false);
        // mean|a * 0.1 qd| = (0.5 + 2.0 + 0) / 3; mean a^2 = 2.25 / 3.
        let expected = -2.0 * 2.5 / 3.0 - 0.1 * 2.25 / 3.0;
        assert!(
            (terms[2] - expected).abs() < 1e-5,
            "{} vs {expected}",
            terms[2]
        );
        assert!((terms[1] - 0.5).abs() < 1e-3);
        assert_eq!(terms[4], -1.0);
    }
}
