//! A new environment written outside the crate, against the public contract only, and trained
//! with the same pipeline for a few PPO updates.
//!
//! The task: keep a torque-driven inverted pendulum upright. A 1 kg rod of length 1 m hangs on a
//! hinge (a rapier multibody revolute joint about y from a fixed anchor). The action `a` in
//! [-1, 1] applies `3 * a` N·m at the hinge. The episode fails when the rod leans more than
//! 0.5 rad from vertical and is truncated after 200 steps of 20 ms. Initial angle and angular
//! velocity are uniform in +/- 0.1 from the scenario seed. Gravity alone (m g l/2 = 4.9 N·m)
//! beats the motor past about 38 degrees, so the policy must act early.
//!
//! Run with `cargo run --release --example pendulum`.

use bevy::prelude::*;
use bevy_rapier3d::plugin::context::{
    RapierContextColliders, RapierContextEntityLink, RapierContextJoints, RapierRigidBodySet,
};
use bevy_rapier3d::prelude::*;
use coachnet::env::articulation::{ContextSetsMut, JointState, read_joint, write_articulation};
use coachnet::physics::InstanceWorld;
use coachnet::prelude::*;
use rand::RngExt;

const MASS: f32 = 1.0;
const LENGTH: f32 = 1.0;
const MAX_TORQUE: f32 = 3.0;
const FAIL_ANGLE: f32 = 0.5;

/// The environment: a Bevy plugin that inserts its spec and fills Actuate, Observe and Reset.
#[derive(Clone, Copy)]
struct PendulumPlugin;

/// Per-instance handle to the rod, kept on the instance entity.
#[derive(Component)]
struct Rod(Entity);

impl Plugin for PendulumPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(EnvSpec {
            name: "pendulum".into(),
            observation_dim: 3,
            action_dim: 1,
            control_dt: 0.02,
            substeps: 2,
            max_episode_steps: 200,
            gravity: [0.0, 0.0, -9.81],
            solver_iterations: 4,
        })
        .add_systems(Startup, spawn)
        .add_systems(Update, actuate.in_set(Stage::Actuate))
        .add_systems(Update, observe.in_set(Stage::Observe))
        .add_systems(Update, reset.in_set(Stage::Reset));
    }
}

fn spawn(mut commands: Commands, instances: Query<(Entity, &EnvInstance, &InstanceWorld)>) {
    for (entity, instance, world) in &instances {
        // Every body goes into the instance's physics world.
        let link = RapierContextEntityLink(world.0);
        let origin = Vec3::new(0.0, 2.0 * instance.index as f32, 0.0);
        let anchor = commands
            .spawn((RigidBody::Fixed, Transform::from_translation(origin), link))
            .id();
        let inertia = MASS * LENGTH * LENGTH / 12.0;
        let rod = commands
            .spawn((
                RigidBody::Dynamic,
                Transform::from_translation(origin + Vec3::Z * LENGTH / 2.0),
                AdditionalMassProperties::MassProperties(MassProperties {
                    local_center_of_mass: Vec3::ZERO,
                    mass: MASS,
                    principal_inertia_local_frame: Quat::IDENTITY,
                    principal_inertia: Vec3::new(inertia, inertia, 1e-3),
                }),
                Sleeping::disabled(),
                link,
                MultibodyJoint::new(
                    anchor,
                    RevoluteJointBuilder::new(Vec3::Y)
                        .local_anchor2(Vec3::new(0.0, 0.0, -LENGTH / 2.0))
                        .into(),
                ),
            ))
            .id();
        commands.entity(entity).insert(Rod(rod));
    }
}

/// Torque about the hinge axis for the whole control step (rapier keeps it across substeps).
fn actuate(
    instances: Query<(&Action, &Rod)>,
    bodies: Query<(&RapierRigidBodyHandle, &RapierContextEntityLink)>,
    mut sets: Query<&mut RapierRigidBodySet>,
) {
    for (action, rod) in &instances {
        let Ok((handle, link)) = bodies.get(rod.0) else {
            continue;
        };
        let Ok(mut set) = sets.get_mut(link.0) else {
            continue;
        };
        if let Some(body) = set.bodies.get_mut(handle.0) {
            body.reset_torques(false);
            body.add_torque(Vec3::Y * MAX_TORQUE * action.0[0].clamp(-1.0, 1.0), false);
        }
    }
}

fn angle_and_speed(
    rod: &Rod,
    joints: &Query<(&RapierMultibodyJointHandle, &RapierContextEntityLink)>,
    sets: &Query<&RapierContextJoints>,
) -> Option<(f32, f32)> {
    let (joint, link) = joints.get(rod.0).ok()?;
    let state = read_joint(sets.get(link.0).ok()?, joint.0)?;
    Some((state.position[0], state.velocity[0]))
}

fn observation(angle: f32, speed: f32) -> [f32; 3] {
    [angle.cos(), angle.sin(), speed]
}

fn observe(
    mut instances: Query<(&Rod, &ResetRequest, &mut Observation, &mut StepOutcome)>,
    joints: Query<(&RapierMultibodyJointHandle, &RapierContextEntityLink)>,
    sets: Query<&RapierContextJoints>,
) {
    for (rod, reset, mut obs, mut outcome) in &mut instances {
        if reset.is_pending() {
            continue;
        }
        let Some((angle, speed)) = angle_and_speed(rod, &joints, &sets) else {
            continue;
        };
        let finite = angle.is_finite() && speed.is_finite();
        obs.0.copy_from_slice(&observation(angle, speed));
        *outcome = StepOutcome {
            // Reward being upright and still.
            reward: 1.0 - angle * angle - 0.01 * speed * speed,
            terminated: finite && angle.abs() > FAIL_ANGLE,
            non_finite: !finite,
        };
    }
}

fn reset(
    mut instances: Query<(&Rod, &mut ResetRequest, &mut Observation)>,
    joints: Query<(&RapierMultibodyJointHandle, &RapierContextEntityLink)>,
    mut sets: Query<(
        &mut RapierRigidBodySet,
        &mut RapierContextJoints,
        &mut RapierContextColliders,
    )>,
) {
    for (rod, mut request, mut obs) in &mut instances {
        let Some(seed) = request.0 else {
            continue;
        };
        let mut rng = scenario_rng(seed);
        let angle = rng.random_range(-0.1..=0.1f32);
        let speed = rng.random_range(-0.1..=0.1f32);
        let Ok((joint, link)) = joints.get(rod.0) else {
            continue;
        };
        let Ok((mut bodies, mut joint_set, mut colliders)) = sets.get_mut(link.0) else {
            continue;
        };
        let written = write_articulation(
            ContextSetsMut {
                bodies: &mut bodies,
                joints: &mut joint_set,
                colliders: &mut colliders,
            },
            &[(joint.0, JointState::single(angle, speed), 0.0)],
        );
        if written.is_ok() {
            obs.0.copy_from_slice(&observation(angle, speed));
            request.0 = None;
        }
    }
}

fn main() -> coachnet::error::Result<()> {
    let config = Config::from_layers(
        r#"
        seed = 3
        n_envs = 8
        total_steps = 40960
        [env]
        name = "pendulum"
        [ppo]
        n_steps = 256
        n_minibatches = 8
        learning_rate = 1e-3
        [eval]
        episodes = 20
        "#,
        &[],
    )?;
    let env = EnvFactory::new("pendulum", PendulumPlugin);
    let dir = std::env::temp_dir().join(format!("coachnet-pendulum-{}", std::process::id()));
    let summary = train(&config, &env, &dir, &TrainOptions { progress: true })?;
    println!(
        "pendulum: {} PPO updates over {} env steps in {:.1} s; evaluation over {} seeds: \
         mean return {:.1}, mean length {:.1} of 200, {} failures; run directory {}",
        summary.updates,
        summary.env_steps_total,
        summary.wall_seconds,
        summary.eval.episodes,
        summary.eval.mean_return,
        summary.eval.mean_length,
        summary.eval.failures,
        dir.display()
    );
    Ok(())
}
