//! An environment's own bodies touching each other: a ball on a plate that a hinge holds level,
//! in separate and shared worlds, never touching another instance's plate.

use bevy::prelude::*;
use bevy_rapier3d::prelude::*;
use coachnet::config::WorldLayout;
use coachnet::env::articulation::JointState;
use coachnet::env::{
    BodyContacts, BodyState, EnvSpec, Environment, InstanceBuilder, Observation, Outcome,
    PhysicsSettings, PhysicsView,
};
use coachnet::envs::factory::EnvFactory;
use coachnet::episode::ScenarioSource;
use coachnet::error::Result;
use coachnet::seed::Scenario;

use crate::support::{instances, pipeline_with};

/// The plate's half thickness and the ball's radius, m.
const PLATE_HALF_THICKNESS: f32 = 0.02;
const BALL_RADIUS: f32 = 0.05;
/// How far above its plate's centre a ball starts, m: more than the plates' spacing.
const DROP: f32 = 0.5;

/// A 0.6 m square plate on a hinge about x from a fixed anchor, held level by a PD torque, and a
/// free ball dropped `DROP` m above its centre. Instance `i`'s plate stands `0.3 i` m lower than
/// instance 0's, every instance at the same x and y, so each ball but instance 0's falls past
/// the plates of the instances before it: in a shared world a ball that touched another
/// instance's plate would come to rest on it, 0.3 m above its own.
#[derive(Clone)]
struct BallOnPlate {
    /// Whether plate and ball touch each other (else both are plain bodies).
    touching: bool,
}

struct Bodies {
    plate: Entity,
    ball: Entity,
    height: f32,
}

impl BallOnPlate {
    fn plate_height(index: usize) -> f32 {
        2.0 - 0.3 * index as f32
    }
}

impl Environment for BallOnPlate {
    type Instance = Bodies;

    fn spec(&self) -> EnvSpec {
        EnvSpec {
            name: "ball-on-plate".into(),
            observation_dim: 2,
            action_dim: 1,
            control_dt: 0.02,
            substeps: 4,
            max_episode_steps: 500,
            gravity: [0.0, 0.0, -9.81],
            solver_iterations: 4,
        }
    }

    fn spawn(&self, builder: &mut InstanceBuilder<'_, '_, '_>) -> Bodies {
        let height = Self::plate_height(builder.index());
        let centre = Vec3::new(0.0, 0.0, height);
        let anchor = builder.body((RigidBody::Fixed, Transform::from_translation(centre)));
        let plate = (
            RigidBody::Dynamic,
            Transform::from_translation(centre),
            Collider::cuboid(0.3, 0.3, PLATE_HALF_THICKNESS),
            ColliderMassProperties::Mass(1.0),
            Sleeping::disabled(),
            MultibodyJoint::new(anchor, RevoluteJointBuilder::new(Vec3::X).into()),
        );
        let ball = (
            RigidBody::Dynamic,
            Transform::from_translation(centre + Vec3::Z * DROP),
            Collider::ball(BALL_RADIUS),
            ColliderMassProperties::Mass(0.1),
            Sleeping::disabled(),
        );
        let contacts = BodyContacts::set(0);
        let (plate, ball) = if self.touching {
            (
                builder.touching_body(contacts, plate),
                builder.touching_body(contacts, ball),
            )
        } else {
            (builder.body(plate), builder.body(ball))
        };
        Bodies {
            plate,
            ball,
            height,
        }
    }

    fn actuate(&self, bodies: &Bodies, _action: &[f32], physics: &mut PhysicsView<'_>) {
        let Some(joint) = physics.joint(bodies.plate) else {
            return;
        };
        let torque = -20.0 * joint.position[0] - 2.0 * joint.velocity[0];
        physics.add_torque(bodies.plate, Vec3::X * torque);
    }

    fn observe(
        &self,
        bodies: &mut Bodies,
        _action: &[f32],
        physics: &PhysicsView<'_>,
        observation: &mut [f32],
    ) -> Option<Outcome> {
        let ball = physics.translation(bodies.ball)?;
        let above = ball.z - bodies.height;
        observation.copy_from_slice(&[above, physics.joint(bodies.plate)?.position[0]]);
        Some(Outcome {
            reward: 1.0,
            terminated: above < -0.5,
        })
    }

    fn reset(
        &self,
        bodies: &mut Bodies,
        _scenario: &mut Scenario,
        physics: &mut PhysicsView<'_>,
        observation: &mut [f32],
    ) -> Result<()> {
        physics.set_joints(&[(bodies.plate, JointState::single(0.0, 0.0), 0.0)])?;
        physics.set_body_state(
            bodies.ball,
            BodyState {
                translation: Vec3::new(0.0, 0.0, bodies.height + DROP),
                rotation: Quat::IDENTITY,
                linear_velocity: Vec3::ZERO,
                angular_velocity: Vec3::ZERO,
            },
        )?;
        observation.copy_from_slice(&[DROP, 0.0]);
        Ok(())
    }
}

/// Each instance's ball height above its own plate's centre after every one of `steps` control
/// steps, with `n_envs` instances in `layout`.
fn heights(touching: bool, layout: WorldLayout, n_envs: usize, steps: usize) -> Vec<Vec<f32>> {
    let physics = PhysicsSettings {
        layout,
        ..PhysicsSettings::default()
    };
    let mut app = coachnet::app::build_app(
        &EnvFactory::environment(BallOnPlate { touching }),
        pipeline_with(
            n_envs,
            ScenarioSource::Seeds(vec![1; n_envs].into()),
            physics,
        ),
        |_, _| Ok(()),
    )
    .unwrap();
    app.update();
    let entities = instances(&mut app);
    (0..steps)
        .map(|_| {
            app.update();
            entities
                .iter()
                .map(|&e| app.world().get::<Observation>(e).unwrap().0[0])
                .collect()
        })
        .collect()
}

#[test]
fn a_ball_stays_on_its_own_plate_for_100_steps_in_separate_and_shared_worlds() {
    let resting = PLATE_HALF_THICKNESS + BALL_RADIUS;
    for layout in [WorldLayout::Separate, WorldLayout::Shared] {
        let trace = heights(true, layout, 3, 100);
        for (step, row) in trace.iter().enumerate() {
            for (instance, &above) in row.iter().enumerate() {
                assert!(
                    above > resting - 0.01,
                    "{layout:?}: instance {instance}'s ball went through its plate at step {step}: {above} m"
                );
                assert!(
                    above < DROP + 0.01,
                    "{layout:?}: instance {instance}'s ball rose above its drop height at step {step}: {above} m"
                );
            }
        }
        for (instance, &above) in trace[99].iter().enumerate() {
            assert!(
                (above - resting).abs() < 0.01,
                "{layout:?}: instance {instance}'s ball rests {above} m above its plate, not {resting}"
            );
        }
    }
}

#[test]
fn plain_bodies_of_one_instance_still_pass_through_each_other() {
    // The default: bodies spawned with `body` touch the scenery alone, so the ball falls
    // through its plate.
    let trace = heights(false, WorldLayout::Separate, 1, 30);
    assert!(
        trace[29][0] < -0.5,
        "the ball is {} m above its plate",
        trace[29][0]
    );
}

/// A raw ECS environment whose Startup system forgets the world link on one body.
#[derive(Clone)]
struct Unlinked;

impl Plugin for Unlinked {
    fn build(&self, app: &mut App) {
        app.insert_resource(EnvSpec {
            name: "unlinked".into(),
            observation_dim: 1,
            action_dim: 1,
            control_dt: 0.02,
            substeps: 1,
            max_episode_steps: 10,
            gravity: [0.0, 0.0, -9.81],
            solver_iterations: 4,
        })
        .add_systems(Startup, |mut commands: Commands| {
            commands.spawn((
                Name::new("lost ball"),
                RigidBody::Dynamic,
                Collider::ball(0.1),
            ));
        });
    }
}

#[test]
#[should_panic(expected = "spawned without a physics world: `lost ball`")]
fn the_raw_ecs_path_refuses_a_body_without_its_world_link() {
    let mut app = coachnet::app::build_app(
        &EnvFactory::new("unlinked", Unlinked),
        pipeline_with(
            1,
            ScenarioSource::Seeds(vec![1].into()),
            PhysicsSettings::default(),
        ),
        |_, _| Ok(()),
    )
    .unwrap();
    app.update();
}
