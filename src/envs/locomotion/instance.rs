//! One robot instance of a locomotion environment: the entities of its bodies and what carries
//! from step to step ([`Robot`]), how its state is read from the physics ([`measure`]), and how
//! it is put in a pose ([`place_robot`]).

use bevy::prelude::*;

use crate::env::PhysicsView;
use crate::env::articulation::{FreeRoot, JointState};
use crate::envs::locomotion::measure::{FreeRootState, RobotState};
use crate::envs::locomotion::model::RobotModel;
use crate::envs::locomotion::robot::RootJoint;
use crate::envs::locomotion::scenario::ScenarioDraw;
use crate::error::{Error, Result};

/// One robot instance: the entities of its bodies, and what carries from one step to the next.
#[derive(Debug, Clone)]
pub struct Robot {
    /// Body entities, by description body index.
    pub bodies: Vec<Entity>,
    /// The fixed anchor of the planar root joint.
    pub anchor: Entity,
    /// The ground collider of the instance's physics world.
    pub ground: Entity,
    /// The instance's terrain blocks (none without the terrain family).
    pub terrain: Vec<Entity>,
    /// Roboschool's `potential`: `-distance to target / dt` at the last observation.
    pub potential: f32,
    /// Forward distance at the last observation, m.
    pub distance: f32,
    /// Control steps taken in the current episode.
    pub step: u32,
    /// Each reward term's sum over the current episode, in
    /// [`REWARD_TERM_NAMES`](crate::envs::locomotion::measure::REWARD_TERM_NAMES) order.
    pub reward_sums: [f64; 5],
    /// What the current scenario drew beyond the joint offsets.
    pub draw: ScenarioDraw,
    /// The feet's contacts as the last observation measured them (none at a reset), for
    /// [`ContactFlags::PreviousStep`](crate::config::ContactFlags::PreviousStep).
    pub last_feet_contact: Vec<bool>,
}

impl Robot {
    /// Whether `entity` is ground the feet may stand on: the flat ground or a terrain block.
    pub(crate) fn is_ground(&self, entity: Entity) -> bool {
        entity == self.ground || self.terrain.contains(&entity)
    }
}

/// Reads the state of one robot; contacts are those the view reports (none right after a
/// reset). `None` before rapier has built the robot.
pub fn measure(model: &RobotModel, robot: &Robot, physics: &PhysicsView<'_>) -> Option<RobotState> {
    let (root, free_root) = match model.description.root_joint {
        RootJoint::Planar => (physics.joint(robot.bodies[model.root])?, None),
        RootJoint::Free => {
            let (root, free) = free_root_state(model, physics, robot.bodies[model.root])?;
            (root, Some(free))
        }
    };
    let mut joint_positions = Vec::with_capacity(model.actuated.len());
    let mut joint_speeds = Vec::with_capacity(model.actuated.len());
    for joint in &model.actuated {
        let state = physics.joint(robot.bodies[joint.child])?;
        joint_positions.push(state.position[0]);
        joint_speeds.push(state.velocity[0]);
    }
    let mut sum = [0.0f32; 2];
    for &e in &robot.bodies {
        let t = physics.translation(e)?;
        sum[0] += t.x;
        sum[1] += t.y;
    }
    let n = robot.bodies.len() as f32;
    // (touches the ground, touches something else)
    let touches = |body: usize| -> (bool, bool) {
        let (mut ground, mut other) = (false, false);
        for partner in physics.contacts(robot.bodies[body]) {
            if robot.is_ground(partner) {
                ground = true;
            } else {
                other = true;
            }
        }
        (ground, other)
    };
    let mut feet_contact = vec![false; model.feet.len()];
    let mut bad_foot_contacts = 0;
    for (k, &foot) in model.feet.iter().enumerate() {
        let (ground, other) = touches(foot);
        feet_contact[k] = ground;
        bad_foot_contacts += other as usize;
    }
    let forbidden_contact = model.fail_on_ground.iter().any(|&b| touches(b).0);
    Some(RobotState {
        root,
        free_root,
        joint_positions,
        joint_speeds,
        parts_xy: [sum[0] / n, sum[1] / n],
        feet_contact,
        bad_foot_contacts,
        forbidden_contact,
    })
}

/// A free root's state from its body: `[x, z, pitch]` offsets from the nominal pose and their
/// rates in the planar part, roll, yaw and the world velocity beside it. Angles are
/// Roboschool's `body_rpy`, the rotation `Rz(yaw) Ry(pitch) Rx(roll)`.
fn free_root_state(
    model: &RobotModel,
    physics: &PhysicsView<'_>,
    body: Entity,
) -> Option<(JointState, FreeRootState)> {
    let origin = Vec3::from_array(model.description.root_origin);
    let position = physics.translation(body)? - origin;
    let (yaw, pitch, roll) = physics.rotation(body)?.to_euler(EulerRot::ZYX);
    let velocity = physics.linear_velocity(body)?;
    let spin = physics.angular_velocity(body)?;
    let root = JointState {
        dofs: 3,
        position: [position.x, position.z, pitch],
        velocity: [velocity.x, velocity.z, spin.y],
    };
    Some((
        root,
        FreeRootState {
            roll,
            yaw,
            velocity: velocity.to_array(),
        },
    ))
}

/// Puts one robot in the pose `joint_positions` (actuated joints) with the root at its nominal
/// pose, the root's planar velocity `root_velocity` (forward m/s, up m/s, pitch rad/s) and every
/// joint velocity zero.
pub fn place_robot(
    model: &RobotModel,
    robot: &Robot,
    joint_positions: &[f32],
    root_velocity: [f32; 3],
    physics: &mut PhysicsView<'_>,
) -> Result<()> {
    if joint_positions.len() != model.actuated.len() {
        return Err(Error::Dimension {
            what: "robot pose".into(),
            expected: model.actuated.len(),
            got: joint_positions.len(),
        });
    }
    let mut targets = vec![(
        robot.bodies[model.root],
        JointState {
            dofs: 3,
            position: [0.0; 3],
            velocity: root_velocity,
        },
        0.0,
    )];
    for (k, joint) in model.actuated.iter().enumerate() {
        targets.push((
            robot.bodies[joint.child],
            JointState::single(joint_positions[k], 0.0),
            model.description.joints[joint.joint].damping,
        ));
    }
    match model.description.root_joint {
        RootJoint::Planar => physics.set_joints(&targets)?,
        RootJoint::Free => {
            let [forward, up, pitch] = root_velocity;
            let root = FreeRoot {
                translation: Vec3::from_array(model.description.root_origin),
                rotation: Quat::IDENTITY,
                linear_velocity: Vec3::new(forward, 0.0, up),
                angular_velocity: Vec3::new(0.0, pitch, 0.0),
            };
            physics.set_free_root_and_joints(root, &targets[1..])?
        }
    }
    for (b, body) in model.description.bodies.iter().enumerate() {
        if body.contact_skin > 0.0 {
            physics.set_contact_skin(robot.bodies[b], body.contact_skin)?;
        }
    }
    let springs: Vec<(Entity, f32, f32)> = (model.springs.iter())
        .map(|s| (robot.bodies[s.child], s.stiffness, s.reference))
        .collect();
    physics.set_joint_springs(&springs)?;
    let armature: Vec<(Entity, f32)> = model
        .actuated
        .iter()
        .map(|joint| {
            (
                robot.bodies[joint.child],
                model.description.joints[joint.joint].armature,
            )
        })
        .filter(|&(_, armature)| armature > 0.0)
        .collect();
    physics.set_armature(&armature)
}
