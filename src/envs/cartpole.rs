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
//!
//! A reset writes the joint coordinates directly and does not restore the world: nothing
//! carries contact state, since nothing collides.

use bevy::prelude::*;
use bevy_rapier3d::prelude::*;

use crate::env::articulation::JointState;
use crate::env::{
    BodyShape, EnvSpec, Environment, InstanceBuilder, Outcome, PhysicsView, Readouts, Visual,
};
use crate::envs::systems::with_instance;
use crate::error::Result;
use crate::seed::Scenario;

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
pub struct CartPole {
    /// Rapier substeps per 20 ms control step ([`SUBSTEPS`] by default).
    pub substeps: usize,
}

impl Default for CartPole {
    fn default() -> Self {
        CartPole { substeps: SUBSTEPS }
    }
}

/// The bodies of one CartPole instance.
#[derive(Debug, Clone, Copy)]
pub struct CartPoleBodies {
    /// The cart (prismatic joint to the anchor).
    pub cart: Entity,
    /// The pole (revolute joint to the cart).
    pub pole: Entity,
}

/// Full CartPole state `[x, x_dot, theta, theta_dot]`.
pub type CartPoleState = [f32; 4];

/// Pole inertia about its centre for the axis of rotation: a uniform rod of length `2l`.
pub fn pole_inertia() -> f32 {
    POLE_MASS * POLE_HALF_LENGTH * POLE_HALF_LENGTH / 3.0
}

/// Whether a state is a failure.
pub fn is_failure(state: &CartPoleState) -> bool {
    state[0].abs() > X_LIMIT || state[2].abs() > THETA_LIMIT
}

/// Draws the initial state of a scenario: uniform in +/- 0.05 on all four variables.
pub fn initial_state(scenario: &mut Scenario) -> CartPoleState {
    std::array::from_fn(|_| scenario.uniform(-INIT_NOISE, INIT_NOISE))
}

/// Reads `[x, x_dot, theta, theta_dot]` from the two joints. `None` before rapier has built them.
pub fn read_state(parts: &CartPoleBodies, physics: &PhysicsView<'_>) -> Option<CartPoleState> {
    let cart = physics.joint(parts.cart)?;
    let pole = physics.joint(parts.pole)?;
    Some([
        cart.position[0],
        cart.velocity[0],
        pole.position[0],
        pole.velocity[0],
    ])
}

/// Puts an instance in `state` (positions and velocities), with zero joint damping.
pub fn set_state(
    parts: &CartPoleBodies,
    state: CartPoleState,
    physics: &mut PhysicsView<'_>,
) -> Result<()> {
    physics.set_joints(&[
        (parts.cart, JointState::single(state[0], state[1]), 0.0),
        (parts.pole, JointState::single(state[2], state[3]), 0.0),
    ])
}

impl Environment for CartPole {
    type Instance = CartPoleBodies;

    fn spec(&self) -> EnvSpec {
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

    fn restores_world(&self) -> bool {
        false
    }

    fn describe_scenario(&self, seed: u64) -> Option<serde_json::Value> {
        let state = initial_state(&mut Scenario::new(seed));
        Some(serde_json::json!({ "seed": seed, "state": state }))
    }

    fn readouts(&self) -> Option<&dyn Readouts<CartPoleBodies>> {
        Some(self)
    }

    fn spawn(&self, builder: &mut InstanceBuilder<'_, '_, '_>) -> CartPoleBodies {
        let origin = Vec3::new(0.0, builder.index() as f32 * INSTANCE_SPACING, 0.0);
        let anchor = builder.body((
            Name::new("cartpole anchor"),
            RigidBody::Fixed,
            Transform::from_translation(origin),
        ));
        let cart = builder.body((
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
            MultibodyJoint::new(anchor, PrismaticJointBuilder::new(Vec3::X).into()),
        ));
        let i = pole_inertia();
        let pole = builder.body((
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
            MultibodyJoint::new(
                cart,
                RevoluteJointBuilder::new(Vec3::Y)
                    .local_anchor1(Vec3::ZERO)
                    .local_anchor2(Vec3::new(0.0, 0.0, -POLE_HALF_LENGTH))
                    .into(),
            ),
        ));
        CartPoleBodies { cart, pole }
    }

    /// The cart's push along x, `10 * a` newtons, for the whole control step.
    fn actuate(&self, parts: &CartPoleBodies, action: &[f32], physics: &mut PhysicsView<'_>) {
        let force = FORCE_MAG * action[0].clamp(-1.0, 1.0);
        physics.add_force(parts.cart, Vec3::new(force, 0.0, 0.0));
    }

    /// The state as the observation, reward 1, and the failure flag.
    fn observe(
        &self,
        parts: &mut CartPoleBodies,
        _action: &[f32],
        physics: &PhysicsView<'_>,
        observation: &mut [f32],
    ) -> Option<Outcome> {
        let state = read_state(parts, physics)?;
        observation.copy_from_slice(&state);
        Some(Outcome {
            reward: 1.0,
            terminated: is_failure(&state),
        })
    }

    fn reset(
        &self,
        parts: &mut CartPoleBodies,
        scenario: &mut Scenario,
        physics: &mut PhysicsView<'_>,
        observation: &mut [f32],
    ) -> Result<()> {
        let state = initial_state(scenario);
        set_state(parts, state, physics)?;
        observation.copy_from_slice(&state);
        Ok(())
    }
}

/// The cart and the pole for Rerun.
impl Readouts<CartPoleBodies> for CartPole {
    fn visual(&self, parts: &CartPoleBodies) -> Option<Visual> {
        Some(Visual {
            bodies: vec![
                (
                    parts.cart,
                    "cart".into(),
                    vec![BodyShape::Cuboid {
                        center: Vec3::ZERO,
                        half_size: Vec3::new(0.25, 0.12, 0.08),
                        rotation: Quat::IDENTITY,
                    }],
                ),
                (
                    parts.pole,
                    "pole".into(),
                    vec![BodyShape::Capsule {
                        from: Vec3::new(0.0, 0.0, -POLE_HALF_LENGTH),
                        to: Vec3::new(0.0, 0.0, POLE_HALF_LENGTH),
                        radius: 0.025,
                    }],
                ),
            ],
            tracked: parts.pole,
        })
    }
}

/// Puts instance `instance` (an [`EnvInstance`](crate::env::EnvInstance) entity) in `state`,
/// outside the schedule (for tests and tools). Returns `false` if the instance's joints do not
/// exist yet.
pub fn force_state(world: &mut World, instance: Entity, state: CartPoleState) -> bool {
    with_instance::<CartPole, bool>(
        world,
        instance,
        Box::new(move |_, parts, physics| set_state(parts, state, physics).is_ok()),
    )
    .unwrap_or(false)
}

/// Reads the state of instance `instance` outside the schedule (for tests and tools).
pub fn state_of(world: &mut World, instance: Entity) -> Option<CartPoleState> {
    with_instance::<CartPole, Option<CartPoleState>>(
        world,
        instance,
        Box::new(|_, parts, physics| read_state(parts, physics)),
    )
    .flatten()
}
