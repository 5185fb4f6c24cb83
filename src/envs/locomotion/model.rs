//! A robot description with the quantities the locomotion environment needs, and its
//! constants (Roboschool's).

use bevy::prelude::*;
use std::sync::Arc;

use crate::env::EnvSpec;
use crate::envs::locomotion::robot::RobotDescription;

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

/// An actuated hinge, derived from the description.
#[derive(Debug, Clone)]
pub struct ActuatedJoint {
    /// Index into the description's joints.
    pub joint: usize,
    /// Child body index.
    pub child: usize,
    /// Parent body index.
    pub parent: usize,
    /// Hinge axis (unit, world frame at the nominal pose).
    pub axis: Vec3,
    /// Torque at |a| = 1, N·m (power * gear).
    pub max_torque: f32,
    /// Range, rad.
    pub lower: f32,
    /// Range, rad.
    pub upper: f32,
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
                    lower: joint.range[0].to_radians(),
                    upper: joint.range[1].to_radians(),
                }
            })
            .collect();
        let index = |name: &String| d.body_index(name).expect("validated contact body");
        RobotModel {
            order: d.topological_bodies(),
            body_origin,
            parent_joint,
            actuated,
            feet: d.contacts.feet.iter().map(index).collect(),
            fail_on_ground: d.contacts.fail_on_ground.iter().map(index).collect(),
            root,
            description: Arc::new(description),
        }
    }

    /// The environment spec for this robot.
    pub fn spec(&self) -> EnvSpec {
        EnvSpec {
            name: self.description.name.clone(),
            observation_dim: self.description.observation_dim(),
            action_dim: self.actuated.len(),
            control_dt: CONTROL_DT,
            substeps: SUBSTEPS,
            max_episode_steps: MAX_STEPS,
            gravity: [0.0, 0.0, -GRAVITY],
            solver_iterations: 4,
        }
    }

    /// Height of the torso reference point at the nominal pose.
    pub fn initial_z(&self) -> f32 {
        self.description.root_origin[2]
    }
}
