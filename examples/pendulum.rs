//! An environment written outside the crate as an `Environment`, and a binary of its own.
//!
//! The task: keep a torque-driven inverted pendulum upright. A 1 kg rod of length 1 m stands on
//! a hinge about y (a multibody revolute joint from a fixed anchor). The action `a` in [-1, 1]
//! applies `3 * a` N·m at the hinge. The episode fails when the rod leans more than 0.5 rad and
//! is truncated after 200 steps of 20 ms. Initial angle and speed are uniform in +/- 0.1.
//!
//! `cargo run --release --example pendulum` trains it for a few PPO updates;
//! `cargo run --release --example pendulum -- <subcommand> ...` is coachnet's whole command line
//! with the pendulum registered beside the built-in environments (`train --set env.name=pendulum`,
//! `scenarios --set env.name=pendulum --seeds 1..4`).

use coachnet::prelude::*;

/// The environment; its constants are written where they are used.
#[derive(Clone)]
struct Pendulum;

impl Environment for Pendulum {
    /// The rod's entity.
    type Instance = Entity;

    fn spec(&self) -> EnvSpec {
        EnvSpec {
            name: "pendulum".into(),
            observation_dim: 3,
            action_dim: 1,
            control_dt: 0.02,
            substeps: 2,
            max_episode_steps: 200,
            gravity: [0.0, 0.0, -9.81],
            solver_iterations: 4,
        }
    }

    fn spawn(&self, builder: &mut InstanceBuilder<'_, '_, '_>) -> Entity {
        let origin = Vec3::new(0.0, 2.0 * builder.index() as f32, 0.0);
        let anchor = builder.body((RigidBody::Fixed, Transform::from_translation(origin)));
        let hinge = RevoluteJointBuilder::new(Vec3::Y).local_anchor2(Vec3::new(0.0, 0.0, -0.5));
        builder.body((
            RigidBody::Dynamic,
            Transform::from_translation(origin + Vec3::Z * 0.5),
            Collider::capsule_z(0.45, 0.05),
            ColliderMassProperties::Mass(1.0),
            Sleeping::disabled(),
            MultibodyJoint::new(anchor, hinge.into()),
        ))
    }

    fn actuate(&self, rod: &Entity, action: &[f32], physics: &mut PhysicsView<'_>) {
        physics.add_torque(*rod, Vec3::Y * 3.0 * action[0].clamp(-1.0, 1.0));
    }

    fn observe(
        &self,
        rod: &mut Entity,
        _action: &[f32],
        physics: &PhysicsView<'_>,
        observation: &mut [f32],
    ) -> Option<Outcome> {
        let joint = physics.joint(*rod)?;
        let (angle, speed) = (joint.position[0], joint.velocity[0]);
        observation.copy_from_slice(&[angle.cos(), angle.sin(), speed]);
        Some(Outcome {
            reward: 1.0 - angle * angle - 0.01 * speed * speed,
            terminated: angle.abs() > 0.5,
        })
    }

    fn reset(
        &self,
        rod: &mut Entity,
        scenario: &mut Scenario,
        physics: &mut PhysicsView<'_>,
        observation: &mut [f32],
    ) -> Result<()> {
        let (angle, speed) = initial_state(scenario);
        physics.set_joints(&[(*rod, JointState::single(angle, speed), 0.0)])?;
        observation.copy_from_slice(&[angle.cos(), angle.sin(), speed]);
        Ok(())
    }

    fn describe_scenario(&self, seed: u64) -> Option<serde_json::Value> {
        let (angle, speed) = initial_state(&mut Scenario::new(seed));
        Some(serde_json::json!({ "seed": seed, "angle": angle, "speed": speed }))
    }
}

/// A scenario's initial angle (rad) and angular speed (rad/s): what `reset` sets and
/// `describe_scenario` reports, drawn in one place so that the two cannot drift apart.
fn initial_state(scenario: &mut Scenario) -> (f32, f32) {
    (scenario.uniform(-0.1, 0.1), scenario.uniform(-0.1, 0.1))
}

fn main() -> anyhow::Result<()> {
    let env = EnvFactory::environment(Pendulum);
    if std::env::args().len() > 1 {
        return coachnet::cli::main(EnvRegistry::builtin().with(env));
    }
    let settings = "seed = 3\nn_envs = 8\ntotal_steps = 40960\n[env]\nname = \"pendulum\"\n\
                    [ppo]\nn_steps = 256\nn_minibatches = 8\nlearning_rate = 1e-3\n\
                    [eval]\nepisodes = 20\n";
    let config = Config::from_layers(settings, &[])?;
    let dir = std::env::temp_dir().join(format!("coachnet-pendulum-{}", std::process::id()));
    let summary = train(&config, &env, &dir, &TrainOptions { progress: true })?;
    println!(
        "pendulum: {} PPO updates over {} env steps in {:.1} s; evaluation over {} seeds: mean \
         return {:.1}, mean length {:.1} of 200, {} failures; run directory {}",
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
