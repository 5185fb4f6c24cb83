//! Roboschool-style planar locomotion: Hopper, Walker2D and HalfCheetah from their robot
//! descriptions, through the public environment contract.
//!
//! Each robot is a rapier multibody: a fixed anchor per instance, a planar root joint (slide x,
//! slide z, hinge y; linear y and angular x, z locked) to the torso, and limited hinges down the
//! limb chains. Robot bodies collide only with the ground.
//!
//! Control dt is 0.0165 s with 4 substeps, and episodes are truncated at 1000 steps. Torque is
//! `power * gear * clip(a, -1, 1)`, applied as equal and opposite torques about the hinge axis on
//! child and parent for every substep of the control step.
//!
//! Observation (clipped to +/- 5), as Roboschool's `calc_state`:
//! `[z - z0, sin(angle to target), cos(angle to target), 0.3 vx, 0.3 vy, 0.3 vz, roll, pitch]`,
//! then per actuated joint `(position scaled to [-1, 1] over its range, 0.1 * joint speed)`,
//! then the 0/1 ground-contact flags of the feet. The walk target is 1 km ahead along +x; motion
//! is planar, so `vy` and `roll` are 0. This observation is also the state CoachNet reads: it
//! holds the whole planar state of the robot (root height, pitch and velocities, every joint's
//! position and speed) plus the contacts, and nothing else that the dynamics depend on.
//!
//! Reward, as Roboschool's forward walkers: alive (+1, or -1 on the failing step) + progress
//! (decrease of the distance to the target per second, from the mean position of the bodies) -
//! 2 * mean|a * scaled joint speed| - 0.1 * mean(a^2) - 0.2 per joint at its limit (|scaled
//! position| > 0.99) - 1 per foot touching anything but the ground (never, here: robot bodies
//! do not collide with each other, as in the MuJoCo models).
//!
//! Failure (`terminated`): torso height at or below `termination.min_torso_z`, |pitch| at or
//! above `termination.max_abs_pitch`, or ground contact of a `contacts.fail_on_ground` body.
//!
//! Reset: the root at its nominal pose with zero velocity, every actuated joint at a seeded
//! uniform offset in +/- 0.1 rad (clipped to its range) with zero velocity, as Roboschool's
//! `robot_specific_reset`. A robot alone in its world (`physics.worlds = "separate"`) first gets
//! its world back as it was after its first step ([`PristineWorld`]), so that no contact state
//! survives the reset and a scenario seed always gives the same episode for the same actions. In
//! a shared world the other robots keep running, so only the robot's own coordinates are reset.

use bevy::prelude::*;
use bevy_rapier3d::plugin::context::{
    RapierContextColliders, RapierContextEntityLink, RapierContextJoints, RapierContextSimulation,
    RapierRigidBodySet,
};
use bevy_rapier3d::prelude::*;
use bevy_rapier3d::rapier::dynamics::JointAxesMask;
use bevy_rapier3d::rapier::geometry::ColliderHandle;
use rand::RngExt;
use std::sync::Arc;

use crate::env::articulation::{ContextSetsMut, JointState, read_joint, write_articulation};
use crate::env::pristine::PristineWorld;
use crate::env::robot::RobotDescription;
use crate::env::{
    Action, EnvInstance, EnvSpec, ForwardDistance, Observation, ResetRequest, StepOutcome,
    scenario_rng,
};
use crate::physics::{InstanceWorld, PhysicsSettings, WorldLayout};
use crate::plugin::Stage;
use crate::telemetry::{BodyShape, Visual};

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

const ROBOT_GROUP: Group = Group::GROUP_1;
const GROUND_GROUP: Group = Group::GROUP_2;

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
#[derive(Resource, Debug, Clone)]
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

/// A locomotion environment for one robot description.
#[derive(Debug, Clone)]
pub struct LocomotionPlugin {
    /// The robot.
    pub model: RobotModel,
}

impl LocomotionPlugin {
    /// The environment for `description`.
    pub fn new(description: RobotDescription) -> Self {
        LocomotionPlugin {
            model: RobotModel::new(description),
        }
    }
}

impl Plugin for LocomotionPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(self.model.spec())
            .insert_resource(self.model.clone())
            .add_systems(Startup, spawn_robots)
            .add_systems(
                Update,
                capture_pristine_worlds
                    .after(PhysicsSet::StepSimulation)
                    .in_set(Stage::Physics),
            )
            .add_systems(Update, apply_torques.in_set(Stage::Actuate))
            .add_systems(Update, observe_robots.in_set(Stage::Observe))
            .add_systems(Update, reset_robots.in_set(Stage::Reset));
    }
}

/// The entities of one robot instance, kept on the instance entity.
#[derive(Component, Debug, Clone)]
pub struct RobotParts {
    /// Body entities, by description body index.
    pub bodies: Vec<Entity>,
    /// The fixed anchor of the planar root joint.
    pub anchor: Entity,
    /// The ground collider of the instance's physics world.
    pub ground: Entity,
    /// The instance's physics world.
    pub world: Entity,
}

/// Per-instance quantities carried between steps (Roboschool's `potential`).
#[derive(Component, Debug, Clone, Copy, Default, PartialEq)]
pub struct WalkerProgress {
    /// `-distance to target / dt` at the last observation.
    pub potential: f32,
}

/// Marks a ground collider.
#[derive(Component, Debug, Clone, Copy)]
pub struct Ground;

fn spawn_robots(
    mut commands: Commands,
    model: Res<RobotModel>,
    instances: Query<(Entity, &EnvInstance, &InstanceWorld)>,
) {
    let d = &model.description;
    let mut grounds: Vec<(Entity, Entity)> = Vec::new();
    let mut rows: Vec<_> = instances.iter().collect();
    rows.sort_by_key(|(_, i, _)| i.index);
    for (entity, _, world) in rows {
        let world = world.0;
        let ground = match grounds.iter().find(|(w, _)| *w == world) {
            Some((_, g)) => *g,
            None => {
                let g = commands
                    .spawn((
                        Name::new("ground"),
                        Ground,
                        Transform::from_xyz(0.0, 0.0, -0.5),
                        Collider::cuboid(2000.0, 20.0, 0.5),
                        Friction {
                            coefficient: GROUND_FRICTION,
                            combine_rule: CoefficientCombineRule::Max,
                        },
                        CollisionGroups::new(GROUND_GROUP, ROBOT_GROUP),
                        RapierContextEntityLink(world),
                    ))
                    .id();
                grounds.push((world, g));
                g
            }
        };
        let root_origin = Vec3::from_array(d.root_origin);
        let anchor = commands
            .spawn((
                Name::new("anchor"),
                RigidBody::Fixed,
                Transform::from_translation(root_origin),
                RapierContextEntityLink(world),
            ))
            .id();
        let mut bodies = vec![Entity::PLACEHOLDER; d.bodies.len()];
        for &b in &model.order {
            let body = &d.bodies[b];
            let origin = model.body_origin[b];
            let shapes: Vec<(Vec3, Quat, Collider)> = body
                .capsules
                .iter()
                .map(|c| {
                    (
                        Vec3::ZERO,
                        Quat::IDENTITY,
                        Collider::capsule(
                            Vec3::from_array(c.from) - origin,
                            Vec3::from_array(c.to) - origin,
                            c.radius,
                        ),
                    )
                })
                .collect();
            let collider = if shapes.len() == 1 {
                shapes.into_iter().next().expect("one shape").2
            } else {
                Collider::compound(shapes)
            };
            let joint = match model.parent_joint[b] {
                None => MultibodyJoint::new(
                    anchor,
                    TypedJoint::GenericJoint(
                        GenericJointBuilder::new(
                            JointAxesMask::LIN_Y | JointAxesMask::ANG_X | JointAxesMask::ANG_Z,
                        )
                        .build(),
                    ),
                ),
                Some(j) => {
                    let joint = &d.joints[j];
                    let parent = d.body_index(&joint.parent).expect("validated");
                    let anchor_point = Vec3::from_array(joint.anchor);
                    MultibodyJoint::new(
                        bodies[parent],
                        RevoluteJointBuilder::new(Vec3::from_array(joint.axis).normalize())
                            .local_anchor1(anchor_point - model.body_origin[parent])
                            .local_anchor2(anchor_point - origin)
                            .limits([joint.range[0].to_radians(), joint.range[1].to_radians()])
                            .into(),
                    )
                }
            };
            bodies[b] = commands
                .spawn((
                    Name::new(body.name.clone()),
                    RigidBody::Dynamic,
                    Transform::from_translation(origin),
                    collider,
                    ColliderMassProperties::Density(body.density.unwrap_or(d.density)),
                    Friction {
                        coefficient: body.friction,
                        combine_rule: CoefficientCombineRule::Max,
                    },
                    CollisionGroups::new(ROBOT_GROUP, GROUND_GROUP),
                    Sleeping::disabled(),
                    RapierContextEntityLink(world),
                    joint,
                ))
                .id();
        }
        let visual = Visual {
            bodies: model
                .order
                .iter()
                .map(|&b| {
                    let origin = model.body_origin[b];
                    let shapes = d.bodies[b]
                        .capsules
                        .iter()
                        .map(|c| BodyShape::Capsule {
                            from: Vec3::from_array(c.from) - origin,
                            to: Vec3::from_array(c.to) - origin,
                            radius: c.radius,
                        })
                        .collect();
                    (bodies[b], d.bodies[b].name.clone(), shapes)
                })
                .collect(),
            tracked: bodies[model.root],
        };
        commands.entity(entity).insert((
            RobotParts {
                bodies,
                anchor,
                ground,
                world,
            },
            WalkerProgress::default(),
            ForwardDistance(0.0),
            visual,
        ));
    }
}

/// Actuate: resets every body's torque, then adds `+tau * axis` on each actuated joint's child
/// and `-tau * axis` on its parent, with the hinge axis turned by the parent's rotation. Rapier
/// keeps user torques across the substeps of the control step.
fn apply_torques(
    model: Res<RobotModel>,
    instances: Query<(&RobotParts, &Action)>,
    handles: Query<&RapierRigidBodyHandle>,
    mut worlds: Query<&mut RapierRigidBodySet>,
) {
    for (parts, action) in &instances {
        let Ok(mut set) = worlds.get_mut(parts.world) else {
            continue;
        };
        let mut body_handles = Vec::with_capacity(parts.bodies.len());
        for &e in &parts.bodies {
            match handles.get(e) {
                Ok(h) => body_handles.push(h.0),
                Err(_) => return,
            }
        }
        for &h in &body_handles {
            if let Some(body) = set.bodies.get_mut(h) {
                body.reset_torques(false);
            }
        }
        for (k, joint) in model.actuated.iter().enumerate() {
            let tau = joint.max_torque * action.0[k].clamp(-1.0, 1.0);
            let parent = body_handles[joint.parent];
            let child = body_handles[joint.child];
            let axis = set
                .bodies
                .get(parent)
                .map_or(joint.axis, |p| *p.rotation() * joint.axis);
            if let Some(body) = set.bodies.get_mut(child) {
                body.add_torque(axis * tau, false);
            }
            if let Some(body) = set.bodies.get_mut(parent) {
                body.add_torque(-axis * tau, false);
            }
        }
    }
}

/// The measured state of one robot.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotState {
    /// Root joint: `[x, z, pitch]` offsets from the nominal pose and their velocities.
    pub root: JointState,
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
    }
}

/// The rapier sets one measurement reads.
struct WorldView<'a> {
    joints: &'a RapierContextJoints,
    bodies: &'a RapierRigidBodySet,
    simulation: Option<&'a RapierContextSimulation>,
}

fn collider_handle(colliders: &Query<&RapierColliderHandle>, e: Entity) -> Option<ColliderHandle> {
    colliders.get(e).ok().map(|h| h.0)
}

/// Reads the state of one robot; contacts are read only when `view.simulation` is given.
fn measure(
    model: &RobotModel,
    parts: &RobotParts,
    view: &WorldView<'_>,
    joint_handles: &Query<&RapierMultibodyJointHandle>,
    body_handles: &Query<&RapierRigidBodyHandle>,
    colliders: &Query<&RapierColliderHandle>,
) -> Option<RobotState> {
    let root_handle = joint_handles.get(parts.bodies[model.root]).ok()?.0;
    let root = read_joint(view.joints, root_handle)?;
    let mut joint_positions = Vec::with_capacity(model.actuated.len());
    let mut joint_speeds = Vec::with_capacity(model.actuated.len());
    for joint in &model.actuated {
        let handle = joint_handles.get(parts.bodies[joint.child]).ok()?.0;
        let state = read_joint(view.joints, handle)?;
        joint_positions.push(state.position[0]);
        joint_speeds.push(state.velocity[0]);
    }
    let mut sum = [0.0f32; 2];
    for &e in &parts.bodies {
        let handle = body_handles.get(e).ok()?.0;
        let t = view.bodies.bodies.get(handle)?.translation();
        sum[0] += t.x;
        sum[1] += t.y;
    }
    let n = parts.bodies.len() as f32;
    let mut feet_contact = vec![false; model.feet.len()];
    let mut bad_foot_contacts = 0;
    let mut forbidden_contact = false;
    if let Some(sim) = view.simulation {
        let ground = collider_handle(colliders, parts.ground)?;
        let touches = |body: usize| -> (bool, bool) {
            let Some(handle) = collider_handle(colliders, parts.bodies[body]) else {
                return (false, false);
            };
            let (mut ground_contact, mut other_contact) = (false, false);
            for pair in sim.narrow_phase.contact_pairs_with(handle) {
                if !pair.has_any_active_contact() {
                    continue;
                }
                let other = if pair.collider1 == handle {
                    pair.collider2
                } else {
                    pair.collider1
                };
                if other == ground {
                    ground_contact = true;
                } else {
                    other_contact = true;
                }
            }
            (ground_contact, other_contact)
        };
        for (k, &foot) in model.feet.iter().enumerate() {
            let (g, o) = touches(foot);
            feet_contact[k] = g;
            bad_foot_contacts += o as usize;
        }
        forbidden_contact = model.fail_on_ground.iter().any(|&b| touches(b).0);
    }
    Some(RobotState {
        root,
        joint_positions,
        joint_speeds,
        parts_xy: [sum[0] / n, sum[1] / n],
        feet_contact,
        bad_foot_contacts,
        forbidden_contact,
    })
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
    obs.extend_from_slice(&[
        z,
        angle_to_target.sin(),
        angle_to_target.cos(),
        0.3 * vx,
        0.0,
        0.3 * vz,
        0.0,
        pitch,
    ]);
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

#[allow(clippy::type_complexity)]
fn observe_robots(
    model: Res<RobotModel>,
    mut instances: Query<(
        &RobotParts,
        &ResetRequest,
        &Action,
        &mut Observation,
        &mut StepOutcome,
        &mut WalkerProgress,
        &mut ForwardDistance,
    )>,
    joint_handles: Query<&RapierMultibodyJointHandle>,
    body_handles: Query<&RapierRigidBodyHandle>,
    colliders: Query<&RapierColliderHandle>,
    worlds: Query<(
        &RapierContextSimulation,
        &RapierContextJoints,
        &RapierRigidBodySet,
    )>,
) {
    for (parts, reset, action, mut obs, mut outcome, mut progress, mut distance) in &mut instances {
        if reset.is_pending() {
            continue;
        }
        let Ok((simulation, joints, bodies)) = worlds.get(parts.world) else {
            continue;
        };
        let view = WorldView {
            joints,
            bodies,
            simulation: Some(simulation),
        };
        let Some(state) = measure(
            &model,
            parts,
            &view,
            &joint_handles,
            &body_handles,
            &colliders,
        ) else {
            continue;
        };
        if !state.is_finite() {
            *outcome = StepOutcome {
                reward: 0.0,
                terminated: false,
                non_finite: true,
            };
            continue;
        }
        let failed = is_failure(&model, &state);
        let terms = reward_terms(&model, &state, &action.0, progress.potential, failed);
        progress.potential = potential(&state);
        distance.0 = state.root.position[0];
        obs.0 = observation(&model, &state);
        *outcome = StepOutcome {
            reward: terms.iter().sum(),
            terminated: failed,
            non_finite: false,
        };
    }
}

/// The reset pose of a scenario: per actuated joint, a uniform offset in +/- 0.1 rad clipped to
/// its range.
pub fn reset_pose(model: &RobotModel, seed: u64) -> Vec<f32> {
    let mut rng = scenario_rng(seed);
    model
        .actuated
        .iter()
        .map(|j| {
            rng.random_range(-RESET_NOISE..=RESET_NOISE)
                .clamp(j.lower, j.upper)
        })
        .collect()
}

/// Puts one robot in the pose `joint_positions` (actuated joints) with the root at its nominal
/// pose and every velocity zero.
fn place_robot(
    model: &RobotModel,
    parts: &RobotParts,
    joint_positions: &[f32],
    joint_handles: &Query<&RapierMultibodyJointHandle>,
    world: (
        Mut<RapierRigidBodySet>,
        Mut<RapierContextJoints>,
        Mut<RapierContextColliders>,
    ),
) -> bool {
    let (mut bodies, mut joints, mut colliders) = world;
    let Ok(root) = joint_handles.get(parts.bodies[model.root]) else {
        return false;
    };
    let mut targets = vec![(
        root.0,
        JointState {
            dofs: 3,
            position: [0.0; 3],
            velocity: [0.0; 3],
        },
        0.0,
    )];
    for (k, joint) in model.actuated.iter().enumerate() {
        let Ok(handle) = joint_handles.get(parts.bodies[joint.child]) else {
            return false;
        };
        targets.push((
            handle.0,
            JointState::single(joint_positions[k], 0.0),
            model.description.joints[joint.joint].damping,
        ));
    }
    write_articulation(
        ContextSetsMut {
            bodies: &mut bodies,
            joints: &mut joints,
            colliders: &mut colliders,
        },
        &targets,
    )
    .is_ok()
}

/// Captures, once, each separate world (it holds exactly one robot), right after rapier's first
/// step, which the spawned robot takes before any episode starts.
fn capture_pristine_worlds(
    mut commands: Commands,
    settings: Res<PhysicsSettings>,
    instances: Query<&RobotParts>,
    joint_handles: Query<&RapierMultibodyJointHandle>,
    worlds: Query<
        (
            Entity,
            &RapierContextSimulation,
            &RapierContextColliders,
            &RapierContextJoints,
            &RapierRigidBodySet,
        ),
        Without<PristineWorld>,
    >,
) {
    if settings.layout != WorldLayout::Separate {
        return;
    }
    for (world, simulation, colliders, joints, bodies) in &worlds {
        let mut robots = instances.iter().filter(|parts| parts.world == world);
        let (Some(parts), None) = (robots.next(), robots.next()) else {
            continue;
        };
        if parts.bodies.iter().all(|&b| joint_handles.contains(b)) {
            commands.entity(world).insert(PristineWorld::capture(
                simulation, colliders, joints, bodies,
            ));
        }
    }
}

#[allow(clippy::type_complexity)]
fn reset_robots(
    model: Res<RobotModel>,
    mut instances: Query<(
        &RobotParts,
        &mut ResetRequest,
        &mut Observation,
        &mut WalkerProgress,
        &mut ForwardDistance,
    )>,
    joint_handles: Query<&RapierMultibodyJointHandle>,
    body_handles: Query<&RapierRigidBodyHandle>,
    colliders: Query<&RapierColliderHandle>,
    mut worlds: Query<(
        &mut RapierRigidBodySet,
        &mut RapierContextJoints,
        &mut RapierContextColliders,
        &mut RapierContextSimulation,
        Option<&PristineWorld>,
    )>,
) {
    for (parts, mut request, mut obs, mut progress, mut distance) in &mut instances {
        let Some(seed) = request.0 else {
            continue;
        };
        let pose = reset_pose(&model, seed);
        let Ok((mut bodies, mut joints, mut collider_set, mut simulation, pristine)) =
            worlds.get_mut(parts.world)
        else {
            continue;
        };
        if let Some(pristine) = pristine {
            pristine.restore(&mut simulation, &mut collider_set, &mut joints, &mut bodies);
        }
        if !place_robot(
            &model,
            parts,
            &pose,
            &joint_handles,
            (bodies, joints, collider_set),
        ) {
            continue;
        }
        let Ok((bodies, joints, _, _, _)) = worlds.get(parts.world) else {
            continue;
        };
        let view = WorldView {
            joints,
            bodies,
            simulation: None,
        };
        let Some(state) = measure(
            &model,
            parts,
            &view,
            &joint_handles,
            &body_handles,
            &colliders,
        ) else {
            continue;
        };
        progress.potential = potential(&state);
        distance.0 = 0.0;
        obs.0 = observation(&model, &state);
        request.0 = None;
    }
}

/// Puts instance `instance` in `joint_positions` with the root at its nominal pose, outside the
/// schedule (for tests and tools). Returns `false` if the robot does not exist yet.
pub fn force_pose(world: &mut World, instance: Entity, joint_positions: Vec<f32>) -> bool {
    use bevy::ecs::system::RunSystemOnce;
    world
        .run_system_once_with(
            |In((instance, pose)): In<(Entity, Vec<f32>)>,
             model: Res<RobotModel>,
             parts: Query<&RobotParts>,
             joint_handles: Query<&RapierMultibodyJointHandle>,
             mut worlds: Query<(
                &mut RapierRigidBodySet,
                &mut RapierContextJoints,
                &mut RapierContextColliders,
            )>| {
                let Ok(parts) = parts.get(instance) else {
                    return false;
                };
                let Ok(world) = worlds.get_mut(parts.world) else {
                    return false;
                };
                place_robot(&model, parts, &pose, &joint_handles, world)
            },
            (instance, joint_positions),
        )
        .unwrap_or(false)
}

/// Measures instance `instance` outside the schedule, contacts included.
pub fn state_of(world: &mut World, instance: Entity) -> Option<RobotState> {
    use bevy::ecs::system::RunSystemOnce;
    world
        .run_system_once_with(
            |In(instance): In<Entity>,
             model: Res<RobotModel>,
             parts: Query<&RobotParts>,
             joint_handles: Query<&RapierMultibodyJointHandle>,
             body_handles: Query<&RapierRigidBodyHandle>,
             colliders: Query<&RapierColliderHandle>,
             worlds: Query<(
                &RapierContextSimulation,
                &RapierContextJoints,
                &RapierRigidBodySet,
            )>| {
                let parts = parts.get(instance).ok()?;
                let (simulation, joints, bodies) = worlds.get(parts.world).ok()?;
                let view = WorldView {
                    joints,
                    bodies,
                    simulation: Some(simulation),
                };
                measure(
                    &model,
                    parts,
                    &view,
                    &joint_handles,
                    &body_handles,
                    &colliders,
                )
            },
            instance,
        )
        .ok()
        .flatten()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::robot::builtin_robot;

    #[test]
    fn scaled_position_maps_the_range_to_unit_interval() {
        assert_eq!(scaled_position(-1.0, -1.0, 3.0), -1.0);
        assert_eq!(scaled_position(3.0, -1.0, 3.0), 1.0);
        assert_eq!(scaled_position(1.0, -1.0, 3.0), 0.0);
    }

    #[test]
    fn reset_noise_is_seeded_and_within_range() {
        let model = RobotModel::new(builtin_robot("hopper").unwrap());
        let a = reset_pose(&model, 5);
        assert_eq!(a, reset_pose(&model, 5));
        assert_ne!(a, reset_pose(&model, 6));
        for (q, j) in a.iter().zip(&model.actuated) {
            assert!(q.abs() <= RESET_NOISE && *q >= j.lower && *q <= j.upper);
        }
    }

    /// Every index of the Hopper observation against a hand-built state.
    #[test]
    fn hopper_observation_layout_by_hand() {
        let model = RobotModel::new(builtin_robot("hopper").unwrap());
        let state = RobotState {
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
