//! The environment-facing components and resources: the spec, the per-instance observation,
//! action and outcome, the reset request, the instance's physics world and what telemetry draws.

use bevy::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::{PhysicsConfig, WorldLayout};

/// Static description of an environment. Inserted as a resource by the environment's plugin.
#[derive(Resource, Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnvSpec {
    /// Name used in configs and reports.
    pub name: String,
    /// Length of [`Observation`].
    pub observation_dim: usize,
    /// Length of [`Action`]; every component lies in [-1, 1].
    pub action_dim: usize,
    /// Control period in seconds: one `app.update()` advances every instance by this much.
    pub control_dt: f32,
    /// Physics substeps per control step (rapier steps of `control_dt / substeps`).
    pub substeps: usize,
    /// Episodes are truncated (not failed) after this many control steps.
    pub max_episode_steps: u32,
    /// Gravity in m/s^2, world frame (z up for the built-in environments).
    pub gravity: [f32; 3],
    /// Rapier solver iterations per substep.
    pub solver_iterations: usize,
}

/// Marks an environment instance entity. `index` is stable for the whole run, `0..n_envs`.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct EnvInstance {
    /// Position of the instance in every batch, `0..n_envs`.
    pub index: usize,
}

/// The observation of an instance, written by the environment in Observe and Reset.
/// Shape `[EnvSpec::observation_dim]`.
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct Observation(pub Vec<f32>);

/// The action to apply this control step, written by Act, each component in [-1, 1].
/// Shape `[EnvSpec::action_dim]`. Instances that are not running get zeros.
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct Action(pub Vec<f32>);

/// What the last control step produced, written by the environment in Observe.
#[derive(Component, Debug, Clone, Copy, Default, PartialEq)]
pub struct StepOutcome {
    /// Reward for the step just taken.
    pub reward: f32,
    /// The episode failed: a terminal state was reached. Never set for the step limit.
    pub terminated: bool,
    /// The physics produced a NaN or infinity. The episode is ended and its last transition
    /// is dropped, never passed on to a learner.
    pub non_finite: bool,
}

/// A pending reset. The pipeline sets the scenario seed; the environment's Reset system takes
/// it (leaving `None`) and sets the instance up from [`scenario_rng`](crate::seed::scenario_rng)`(seed)`.
#[derive(Component, Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ResetRequest(pub Option<u64>);

impl ResetRequest {
    /// Whether the instance is waiting for the Reset stage (and therefore not running).
    pub fn is_pending(&self) -> bool {
        self.0.is_some()
    }
}

/// Forward progress of an instance along the task direction (metres), for locomotion
/// environments. Optional: environments that have no notion of distance leave it out.
#[derive(Component, Debug, Clone, Copy, Default, PartialEq)]
pub struct ForwardDistance(pub f32);

/// The current episode's sum of each reward term, for environments that name their terms
/// ([`Readouts::reward_term_names`](crate::env::Readouts::reward_term_names)).
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct RewardTerms {
    /// The terms' names.
    pub names: &'static [&'static str],
    /// Their sums over the episode so far, in `names` order.
    pub sums: Vec<f64>,
}

impl PhysicsSettings {
    /// The settings of a run's `[physics]` section (no timers).
    pub fn from_config(physics: &PhysicsConfig) -> Self {
        PhysicsSettings {
            layout: physics.worlds,
            threads: physics.threads,
            counters: false,
        }
    }
}

/// The natural frequency, Hz, of contacts against fixed bodies (the ground, scenery) in place of
/// rapier's default, where a config sets `physics.ground_contact_frequency`; the worlds take it
/// when they are spawned.
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct GroundContactFrequency(pub f32);

/// The rapier context that holds an instance's bodies.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq)]
pub struct InstanceWorld(pub Entity);

/// Physics settings of an App.
#[derive(Resource, Debug, Clone, Copy, PartialEq)]
pub struct PhysicsSettings {
    /// World layout.
    pub layout: WorldLayout,
    /// Threads that step separate worlds (the calling thread counts as one).
    pub threads: usize,
    /// Record rapier's per-stage timers (for the throughput benchmark). They read zero unless
    /// the crate is built with the `physics-profiler` feature.
    pub counters: bool,
}

impl Default for PhysicsSettings {
    fn default() -> Self {
        PhysicsSettings {
            layout: WorldLayout::Separate,
            threads: 1,
            counters: false,
        }
    }
}

/// A shape of a body, in the body's frame.
#[derive(Debug, Clone, PartialEq)]
pub enum BodyShape {
    /// A capsule between two points.
    Capsule {
        /// One end, m.
        from: Vec3,
        /// Other end, m.
        to: Vec3,
        /// Radius, m.
        radius: f32,
    },
    /// A box.
    Cuboid {
        /// Centre, m.
        center: Vec3,
        /// Half extents along the box's own axes, m.
        half_size: Vec3,
        /// Orientation of the box's axes.
        rotation: Quat,
    },
    /// A cylinder with flat ends between two points.
    Cylinder {
        /// Centre of one end, m.
        from: Vec3,
        /// Centre of the other, m.
        to: Vec3,
        /// Radius, m.
        radius: f32,
    },
    /// A ball.
    Sphere {
        /// Centre, m.
        center: Vec3,
        /// Radius, m.
        radius: f32,
    },
}

/// What an environment shows of an instance: its bodies (entity, name, shapes) and the body
/// whose path is drawn. Environments put this on their instance entities; without it only
/// verdicts and outcomes are logged.
#[derive(Component, Debug, Clone)]
pub struct Visual {
    /// Bodies with their names and shapes.
    pub bodies: Vec<(Entity, String, Vec<BodyShape>)>,
    /// The body whose path is drawn (the torso, the cart).
    pub tracked: Entity,
}

/// What the scenario put in an instance's world and did to it, for telemetry: the boxes of its
/// scenery in this episode and the pushes of the step just taken. Empty for environments
/// without scenario families.
#[derive(Component, Debug, Clone, Default, PartialEq)]
pub struct ScenarioMarks {
    /// Scenery boxes, `(centre, half extents)`, m, world frame; set at every reset.
    pub boxes: Vec<(Vec3, Vec3)>,
    /// Pushes of the step just taken, `(point, impulse)`, m and N·s, world frame.
    pub pushes: Vec<(Vec3, Vec3)>,
}
