//! A robot description with the quantities the locomotion environment needs, and its
//! constants (Roboschool's).

use bevy::prelude::*;
use std::sync::Arc;

use crate::env::EnvSpec;
use crate::envs::locomotion::robot::{JointKind, RobotDescription};

/// Control period, s (Roboschool's scene timestep).
pub const CONTROL_DT: f32 = 0.0165;
/// Physics substeps per control step.
pub const SUBSTEPS: usize = 4;
/// Step limit.
pub const MAX_STEPS: u32 = 1000;
/// Gravity, m/s^2.
pub const GRAVITY: f32 = 9.8;
/// Half-width of the reset noise on joint positions, rad.
pub const RESET_NOISE: f32 = 0.1;
/// Observation clip.
pub const OBS_CLIP: f32 = 5.0;
/// Ground friction (combined with each body's by maximum).
pub const GROUND_FRICTION: f32 = 0.8;
/// Distance of the walk target along +x, m.
pub const TARGET_DISTANCE: f32 = 1000.0;
/// Reward weights (Roboschool forward walker).
pub const ELECTRICITY_COST: f32 = -2.0;
/// Cost of squared actions.
pub const STALL_TORQUE_COST: f32 = -0.1;
/// Cost per joint at its limit.
pub const JOINTS_AT_LIMIT_COST: f32 = -0.2;
/// Cost per foot touching something other than the ground.
pub const FOOT_COLLISION_COST: f32 = -1.0;

/// An actuated hinge or slide, derived from the description.
#[derive(Debug, Clone)]
pub struct ActuatedJoint {
    /// Whether it turns or slides.
    pub kind: JointKind,
    /// Index into the description's joints.
    pub joint: usize,
    /// Child body index.
    pub child: usize,
    /// Parent body index.
    pub parent: usize,
    /// Axis (unit, world frame at the nominal pose).
    pub axis: Vec3,
    /// Torque at |a| = 1, N·m (power * gear); force, N, on a slide.
    pub max_torque: f32,
    /// Range, rad.
    pub lower: f32,
    /// Range, rad.
    pub upper: f32,
    /// Whether the simulation enforces the range.
    pub limited: bool,
}

/// A joint with a spring (MuJoCo's `stiffness`), derived from the description.
#[derive(Debug, Clone)]
pub struct JointSpring {
    /// Child body index (the joint is the one that attaches it).
    pub child: usize,
    /// Stiffness, N·m/rad (N/m on a slide).
    pub stiffness: f32,
    /// Where the spring pulls towards, rad (m on a slide).
    pub reference: f32,
}

/// A robot description with the quantities the systems need, inserted as a resource.
#[derive(Debug, Clone)]
pub struct RobotModel {
    /// The description.
    pub description: Arc<RobotDescription>,
    /// Bodies with parents before children.
    pub order: Vec<usize>,
    /// Each body's frame origin at the nominal pose: the root origin for the root, the parent
    /// joint's anchor for the others.
    pub body_origin: Vec<Vec3>,
    /// The joint whose child each body is (none for the root).
    pub parent_joint: Vec<Option<usize>>,
    /// Actuated joints in action (and observation) order.
    pub actuated: Vec<ActuatedJoint>,
    /// The joints with a spring, in the description's order.
    pub springs: Vec<JointSpring>,
    /// Body indices of the feet, in observation order.
    pub feet: Vec<usize>,
    /// Body indices whose ground contact is a failure.
    pub fail_on_ground: Vec<usize>,
    /// Root body index.
    pub root: usize,
}

impl RobotModel {
    /// Derives the model from a validated description.
    pub fn new(description: RobotDescription) -> Self {
        let d = &description;
        let root = d.body_index(&d.root).expect("validated root");
        let mut parent_joint = vec![None; d.bodies.len()];
        let mut body_origin = vec![Vec3::from_array(d.root_origin); d.bodies.len()];
        for (j, joint) in d.joints.iter().enumerate() {
            let child = d.body_index(&joint.child).expect("validated child");
            parent_joint[child] = Some(j);
            body_origin[child] = Vec3::from_array(joint.anchor);
        }
        let actuated = d
            .actuators
            .iter()
            .map(|a| {
                let j = d.joint_index(&a.joint).expect("validated joint");
                let joint = &d.joints[j];
                ActuatedJoint {
                    joint: j,
                    child: d.body_index(&joint.child).expect("validated"),
                    parent: d.body_index(&joint.parent).expect("validated"),
                    axis: Vec3::from_array(joint.axis).normalize(),
                    max_torque: d.power * a.gear,
                    kind: joint.kind,
                    lower: joint.to_simulation(joint.range[0]),
                    upper: joint.to_simulation(joint.range[1]),
                    limited: joint.limited,
                }
            })
            .collect();
        let springs = (d.joints.iter())
            .filter(|joint| joint.stiffness > 0.0)
            .map(|joint| JointSpring {
                child: d.body_index(&joint.child).expect("validated"),
                stiffness: joint.stiffness,
                reference: joint.to_simulation(joint.spring_reference),
            })
            .collect();
        let index = |name: &String| d.body_index(name).expect("validated contact body");
        RobotModel {
            order: d.topological_bodies(),
            body_origin,
            parent_joint,
            actuated,
            springs,
            feet: d.contacts.feet.iter().map(index).collect(),
            fail_on_ground: d.contacts.fail_on_ground.iter().map(index).collect(),
            root,
            description: Arc::new(description),
        }
    }

    /// The environment spec for this robot: Roboschool's timing and gravity, with the robot
    /// file's gravity where it names one, and at least [`substeps_for`] its timestep.
    pub fn spec(&self) -> EnvSpec {
        let d = &self.description;
        EnvSpec {
            name: d.name.clone(),
            observation_dim: d.observation_dim(),
            action_dim: self.actuated.len(),
            control_dt: CONTROL_DT,
            substeps: d.timestep.map_or(SUBSTEPS, |step| {
                substeps_for(CONTROL_DT, step).max(SUBSTEPS)
            }),
            max_episode_steps: MAX_STEPS,
            gravity: d.gravity.unwrap_or([0.0, 0.0, -GRAVITY]),
            solver_iterations: 4,
        }
    }

    /// Height of the torso reference point at the nominal pose, m.
    pub fn initial_z(&self) -> f32 {
        (self.description.root_height).unwrap_or(self.description.root_origin[2])
    }
}

/// The fewest substeps that split `control_dt` into steps no longer than `timestep` (both s),
/// allowing for the rounding of the division.
pub fn substeps_for(control_dt: f32, timestep: f32) -> usize {
    ((control_dt / timestep) * (1.0 - 1e-5)).ceil().max(1.0) as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    /// By hand: 0.0165 s in steps of at most 0.002 s needs 9 (8.25 rounds up); in steps of
    /// 0.004125 s exactly 4, though the division gives 4.0000005 in f32; 0.05 s needs 1.
    #[test]
    fn substeps_cover_the_control_period_in_steps_no_longer_than_the_timestep() {
        assert_eq!(substeps_for(0.0165, 0.002), 9);
        assert_eq!(substeps_for(0.0165, 0.004125), 4);
        assert_eq!(substeps_for(0.0165, 0.05), 1);
    }

    /// A robot file's timestep and gravity reach the spec; without them it is Roboschool's.
    #[test]
    fn a_robots_timestep_and_gravity_reach_the_spec() {
        let mut robot = crate::envs::locomotion::robot::builtin_robot("hopper").unwrap();
        let plain = RobotModel::new(robot.clone()).spec();
        assert_eq!((plain.substeps, plain.gravity), (4, [0.0, 0.0, -9.8]));
        robot.timestep = Some(0.002);
        robot.gravity = Some([0.0, 0.0, -1.62]);
        let own = RobotModel::new(robot.clone()).spec();
        assert_eq!((own.substeps, own.gravity), (9, [0.0, 0.0, -1.62]));
        assert_eq!(own.control_dt, plain.control_dt);
        robot.timestep = Some(0.01);
        assert_eq!(
            RobotModel::new(robot).spec().substeps,
            4,
            "never fewer than Roboschool's"
        );
    }
}
