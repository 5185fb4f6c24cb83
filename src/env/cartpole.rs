//! CartPole, simulated by rapier, with the physical parameters of the classic control task.
//!
//! A cart slides on a prismatic joint along x; a pole hangs on a revolute joint about y at the
//! cart's origin. Both joints are multibody (reduced-coordinate) joints from a fixed anchor, so
//! the constraint is exact and the only integration error is rapier's time step. The pole is a
//! uniform rod: mass 0.1 kg, half-length 0.5 m, centre of mass 0.5 m above the pivot, inertia
//! about its centre `m l^2 / 3`, which are the equations of motion of Gymnasium's CartPole.
//! The bodies carry no colliders: nothing touches anything.
//!
//! Observation `[x, x_dot, theta, theta_dot]` (m, m/s, rad, rad/s); theta is positive when the
//! pole leans towards +x. Action `a` in [-1, 1] pushes the cart with `10 * a` newtons along x for
//! the whole control step. Reward 1 per step. Terminated when `|x| > 2.4` or `|theta| > 12 deg`;
//! truncated at 500 steps. Initial state uniform in +/- 0.05 on all four.

use bevy::prelude::*;
use bevy_rapier3d::plugin::context::{
    RapierContextColliders, RapierContextEntityLink, RapierContextJoints, RapierRigidBodySet,
};
use bevy_rapier3d::prelude::*;
use rand::RngExt;

use crate::env::articulation::{ContextSetsMut, JointState, read_joint, write_articulation};
use crate::env::{
    Action, EnvInstance, EnvSpec, Observation, ResetRequest, StepOutcome, scenario_rng,
};
use crate::physics::InstanceWorld;
use crate::plugin::Stage;
use crate::telemetry::{BodyShape, Visual};

/// Cart mass, kg.
pub const CART_MASS: f32 = 1.0;
/// Pole mass, kg.
pub const POLE_MASS: f32 = 0.1;
/// Pole half-length (pivot to centre of mass), m.
pub const POLE_HALF_LENGTH: f32 = 0.5;
/// Gravity, m/s^2.
pub const GRAVITY: f32 = 9.8;
/// Force at `|a| = 1`, N.
pub const FORCE_MAG: f32 = 10.0;
/// Control period, s.
pub const CONTROL_DT: f32 = 0.02;
/// Rapier substeps per control step.
pub const SUBSTEPS: usize = 4;
/// Cart position limit, m.
pub const X_LIMIT: f32 = 2.4;
/// Pole angle limit, rad (12 degrees).
pub const THETA_LIMIT: f32 = 12.0 * std::f32::consts::PI / 180.0;
/// Step limit.
pub const MAX_STEPS: u32 = 500;
/// Half-width of the uniform initial-state noise.
pub const INIT_NOISE: f32 = 0.05;
/// Spacing between instances along y, m (for viewing only; instances never interact).
const INSTANCE_SPACING: f32 = 1.0;

/// The CartPole environment.
#[derive(Debug, Clone, Copy)]
pub struct CartPolePlugin {
    /// Rapier substeps per 20 ms control step ([`SUBSTEPS`] by default).
    pub substeps: usize,
}

impl Default for CartPolePlugin {
    fn default() -> Self {
        CartPolePlugin { substeps: SUBSTEPS }
    }
}

/// The bodies of one CartPole instance, kept on the instance entity.
#[derive(Component, Debug, Clone, Copy)]
pub struct CartPoleBodies {
    /// The cart (prismatic joint to the anchor).
    pub cart: Entity,
    /// The pole (revolute joint to the cart).
    pub pole: Entity,
}

/// Full CartPole state `[x, x_dot, theta, theta_dot]`.
pub type CartPoleState = [f32; 4];

impl CartPolePlugin {
    /// The environment's spec.
    pub fn spec(&self) -> EnvSpec {
        EnvSpec {
            name: "cartpole".into(),
            observation_dim: 4,
            action_dim: 1,
            control_dt: CONTROL_DT,
            substeps: self.substeps,
            max_episode_steps: MAX_STEPS,
            gravity: [0.0, 0.0, -GRAVITY],
            solver_iterations: 4,
        }
    }
}

impl Plugin for CartPolePlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(self.spec())
            .add_systems(Startup, spawn_cartpoles)
            .add_systems(Update, push_carts.in_set(Stage::Actuate))
            .add_systems(Update, observe_cartpoles.in_set(Stage::Observe))
            .add_systems(Update, reset_cartpoles.in_set(Stage::Reset));
    }
}

/// Pole inertia about its centre for the axis of rotation: a uniform rod of length `2l`.
pub fn pole_inertia() -> f32 {
    POLE_MASS * POLE_HALF_LENGTH * POLE_HALF_LENGTH / 3.0
}

fn spawn_cartpoles(
    mut commands: Commands,
    instances: Query<(Entity, &EnvInstance, &InstanceWorld)>,
) {
    for (entity, instance, world) in &instances {
        let origin = Vec3::new(0.0, instance.index as f32 * INSTANCE_SPACING, 0.0);
        let link = RapierContextEntityLink(world.0);
        let anchor = commands
            .spawn((
                Name::new("cartpole anchor"),
                RigidBody::Fixed,
                Transform::from_translation(origin),
                link,
            ))
            .id();
        let cart = commands
            .spawn((
                Name::new("cart"),
                RigidBody::Dynamic,
                Transform::from_translation(origin),
                AdditionalMassProperties::MassProperties(MassProperties {
                    local_center_of_mass: Vec3::ZERO,
                    mass: CART_MASS,
                    principal_inertia_local_frame: Quat::IDENTITY,
                    principal_inertia: Vec3::splat(0.1),
                }),
                Sleeping::disabled(),
                link,
                MultibodyJoint::new(anchor, PrismaticJointBuilder::new(Vec3::X).into()),
            ))
            .id();
        let i = pole_inertia();
        let pole = commands
            .spawn((
                Name::new("pole"),
                RigidBody::Dynamic,
                Transform::from_translation(origin + Vec3::Z * POLE_HALF_LENGTH),
                AdditionalMassProperties::MassProperties(MassProperties {
                    local_center_of_mass: Vec3::ZERO,
                    mass: POLE_MASS,
                    principal_inertia_local_frame: Quat::IDENTITY,
                    // The y component matters (the hinge axis); x and z only keep the body
                    // well-conditioned.
                    principal_inertia: Vec3::new(i, i, 1e-4),
                }),
                Sleeping::disabled(),
                link,
                MultibodyJoint::new(
                    cart,
                    RevoluteJointBuilder::new(Vec3::Y)
                        .local_anchor1(Vec3::ZERO)
                        .local_anchor2(Vec3::new(0.0, 0.0, -POLE_HALF_LENGTH))
                        .into(),
                ),
            ))
            .id();
        commands.entity(entity).insert((
            CartPoleBodies { cart, pole },
            Visual {
                bodies: vec![
                    (
                        cart,
                        "cart".into(),
                        vec![BodyShape::Cuboid {
                            half_size: Vec3::new(0.25, 0.12, 0.08),
                        }],
                    ),
                    (
                        pole,
                        "pole".into(),
                        vec![BodyShape::Capsule {
                            from: Vec3::new(0.0, 0.0, -POLE_HALF_LENGTH),
                            to: Vec3::new(0.0, 0.0, POLE_HALF_LENGTH),
                            radius: 0.025,
                        }],
                    ),
                ],
                tracked: pole,
            },
        ));
    }
}

/// Actuate: sets the cart's force for the whole control step. Rapier keeps user forces across
/// substeps until they are reset, so the force is reset and added once per control step.
fn push_carts(
    instances: Query<(&Action, &CartPoleBodies)>,
    bodies: Query<(&RapierRigidBodyHandle, &RapierContextEntityLink)>,
    mut contexts: Query<&mut RapierRigidBodySet>,
) {
    for (action, parts) in &instances {
        let Ok((handle, link)) = bodies.get(parts.cart) else {
            continue;
        };
        let Ok(mut set) = contexts.get_mut(link.0) else {
            continue;
        };
        let force = FORCE_MAG * action.0[0].clamp(-1.0, 1.0);
        if let Some(body) = set.bodies.get_mut(handle.0) {
            body.reset_forces(false);
            body.add_force(Vec3::new(force, 0.0, 0.0), false);
        }
    }
}

/// Reads `[x, x_dot, theta, theta_dot]` from the two joints. `None` before rapier has built them.
pub fn read_state(
    parts: &CartPoleBodies,
    joints: &Query<(&RapierMultibodyJointHandle, &RapierContextEntityLink)>,
    contexts: &Query<&RapierContextJoints>,
) -> Option<CartPoleState> {
    let (cart_joint, link) = joints.get(parts.cart).ok()?;
    let (pole_joint, _) = joints.get(parts.pole).ok()?;
    let set = contexts.get(link.0).ok()?;
    let cart = read_joint(set, cart_joint.0)?;
    let pole = read_joint(set, pole_joint.0)?;
    Some([
        cart.position[0],
        cart.velocity[0],
        pole.position[0],
        pole.velocity[0],
    ])
}

/// Whether a state is a failure.
pub fn is_failure(state: &CartPoleState) -> bool {
    state[0].abs() > X_LIMIT || state[2].abs() > THETA_LIMIT
}

/// Observe: writes the observation, reward 1 and the failure flag.
fn observe_cartpoles(
    mut instances: Query<(
        &CartPoleBodies,
        &ResetRequest,
        &mut Observation,
        &mut StepOutcome,
    )>,
    joints: Query<(&RapierMultibodyJointHandle, &RapierContextEntityLink)>,
    contexts: Query<&RapierContextJoints>,
) {
    for (parts, reset, mut obs, mut outcome) in &mut instances {
        if reset.is_pending() {
            continue;
        }
        let Some(state) = read_state(parts, &joints, &contexts) else {
            continue;
        };
        let finite = state.iter().all(|v| v.is_finite());
        obs.0.copy_from_slice(&state);
        *outcome = StepOutcome {
            reward: 1.0,
            terminated: finite && is_failure(&state),
            non_finite: !finite,
        };
    }
}

/// Draws the initial state of a scenario: uniform in +/- 0.05 on all four variables.
pub fn initial_state(seed: u64) -> CartPoleState {
    let mut rng = scenario_rng(seed);
    std::array::from_fn(|_| rng.random_range(-INIT_NOISE..=INIT_NOISE))
}

/// Puts an instance in `state` (positions and velocities), with zero joint damping.
pub fn set_state(
    parts: &CartPoleBodies,
    state: CartPoleState,
    joints: &Query<(&RapierMultibodyJointHandle, &RapierContextEntityLink)>,
    contexts: &mut Query<(
        &mut RapierRigidBodySet,
        &mut RapierContextJoints,
        &mut RapierContextColliders,
    )>,
) -> bool {
    let (Ok((cart_joint, link)), Ok((pole_joint, _))) =
        (joints.get(parts.cart), joints.get(parts.pole))
    else {
        return false;
    };
    let Ok((mut bodies, mut joint_set, mut colliders)) = contexts.get_mut(link.0) else {
        return false;
    };
    write_articulation(
        ContextSetsMut {
            bodies: &mut bodies,
            joints: &mut joint_set,
            colliders: &mut colliders,
        },
        &[
            (cart_joint.0, JointState::single(state[0], state[1]), 0.0),
            (pole_joint.0, JointState::single(state[2], state[3]), 0.0),
        ],
    )
    .is_ok()
}

/// Puts instance `instance` (an [`EnvInstance`] entity) in `state`, outside the schedule (for
/// tests and tools). Returns `false` if the instance's joints do not exist yet.
pub fn force_state(world: &mut World, instance: Entity, state: CartPoleState) -> bool {
    use bevy::ecs::system::RunSystemOnce;
    world
        .run_system_once_with(
            |In((instance, state)): In<(Entity, CartPoleState)>,
             parts: Query<&CartPoleBodies>,
             joints: Query<(&RapierMultibodyJointHandle, &RapierContextEntityLink)>,
             mut contexts: Query<(
                &mut RapierRigidBodySet,
                &mut RapierContextJoints,
                &mut RapierContextColliders,
            )>| {
                parts
                    .get(instance)
                    .is_ok_and(|p| set_state(p, state, &joints, &mut contexts))
            },
            (instance, state),
        )
        .unwrap_or(false)
}

/// Reads the state of instance `instance` outside the schedule (for tests and tools).
pub fn state_of(world: &mut World, instance: Entity) -> Option<CartPoleState> {
    use bevy::ecs::system::RunSystemOnce;
    world
        .run_system_once_with(
            |In(instance): In<Entity>,
             parts: Query<&CartPoleBodies>,
             joints: Query<(&RapierMultibodyJointHandle, &RapierContextEntityLink)>,
             contexts: Query<&RapierContextJoints>| {
                parts
                    .get(instance)
                    .ok()
                    .and_then(|p| read_state(p, &joints, &contexts))
            },
            instance,
        )
        .ok()
        .flatten()
}

/// Reset: sets up the seeded scenario and writes its first observation.
fn reset_cartpoles(
    mut instances: Query<(&CartPoleBodies, &mut ResetRequest, &mut Observation)>,
    joints: Query<(&RapierMultibodyJointHandle, &RapierContextEntityLink)>,
    mut contexts: Query<(
        &mut RapierRigidBodySet,
        &mut RapierContextJoints,
        &mut RapierContextColliders,
    )>,
) {
    for (parts, mut reset, mut obs) in &mut instances {
        let Some(seed) = reset.0 else {
            continue;
        };
        let state = initial_state(seed);
        if set_state(parts, state, &joints, &mut contexts) {
            obs.0.copy_from_slice(&state);
            reset.0 = None;
        }
    }
}
