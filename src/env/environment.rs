//! The [`Environment`] trait: an environment in five methods, run by
//! [`EnvironmentPlugin`](crate::envs::plugin::EnvironmentPlugin), and [`Readouts`], the
//! optional part that reports more of an instance for Rerun and evaluation, and
//! [`ScenarioFamilies`], the scenario families an environment may take from the config.

use bevy::math::Vec3;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::config::Config;

use crate::env::spec::{EnvSpec, Visual};
use crate::env::view::{InstanceBuilder, PhysicsView};
use crate::error::Result;
use crate::seed::Scenario;

/// The two strata of a scenario distribution that declares a hard case.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Stratum {
    /// The common scenarios.
    Easy,
    /// The rare ones that need a skill of their own.
    Hard,
}

impl Stratum {
    /// Whether this is the hard stratum.
    pub fn is_hard(self) -> bool {
        self == Stratum::Hard
    }

    /// The config, log and report name: `easy` or `hard`.
    pub fn name(self) -> &'static str {
        match self {
            Stratum::Easy => "easy",
            Stratum::Hard => "hard",
        }
    }
}

/// What one control step gave, as the environment measures it after the physics.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Outcome {
    /// Reward for the step just taken.
    pub reward: f32,
    /// The episode failed: a terminal state was reached. Never set for the step limit, which
    /// the pipeline enforces from [`EnvSpec::max_episode_steps`].
    pub terminated: bool,
}

/// An environment: its spec, and what happens to one instance of it at spawn, at every control
/// step (actuate, then observe after the physics) and at every reset.
///
/// The framework does everything else. It spawns the instances and their physics worlds, links
/// every body to its instance's world, puts colliders in collision groups so that no contact
/// crosses instances in a shared world (bodies touch each other only where
/// [`InstanceBuilder::touching_body`] says so), clears forces and torques before each Actuate (so what
/// `actuate` adds holds for exactly one control step, all its substeps), calls `actuate` and
/// `observe` only for running instances, marks a step non-finite when `observe` says so or
/// writes a NaN or infinity, and resets an instance only when its [`ResetRequest`] is pending,
/// first putting its world back as it was after its first step (when
/// [`restores_world`](Environment::restores_world) is on and the instance has its own world),
/// then clearing the request once `reset` succeeds.
///
/// [`ResetRequest`]: crate::env::spec::ResetRequest
pub trait Environment: Send + Sync + 'static {
    /// What the environment keeps per instance: the entities of its bodies, and any state carried
    /// from one step to the next (a potential, a distance).
    type Instance: Send + Sync + 'static;

    /// Observation and action sizes, control period, substeps, step limit, gravity and solver
    /// iterations.
    fn spec(&self) -> EnvSpec;

    /// Spawns the bodies of one instance with `builder`, which links them to the instance's
    /// physics world, and returns what the instance keeps.
    fn spawn(&self, builder: &mut InstanceBuilder<'_, '_, '_>) -> Self::Instance;

    /// Turns `action` (each component in [-1, 1]) into forces and torques for this control step.
    fn actuate(&self, instance: &Self::Instance, action: &[f32], physics: &mut PhysicsView<'_>);

    /// Writes the observation after the physics step (`observation` has
    /// [`EnvSpec::observation_dim`] entries) and returns the step's reward and failure, or
    /// `None` when the state is not finite.
    fn observe(
        &self,
        instance: &mut Self::Instance,
        action: &[f32],
        physics: &PhysicsView<'_>,
        observation: &mut [f32],
    ) -> Option<Outcome>;

    /// Sets the instance up for `scenario`, drawing everything random from it, and writes the
    /// first observation. An error leaves the reset pending, to be tried again next step.
    fn reset(
        &self,
        instance: &mut Self::Instance,
        scenario: &mut Scenario,
        physics: &mut PhysicsView<'_>,
        observation: &mut [f32],
    ) -> Result<()>;

    /// What a reset on scenario `seed` draws, as a JSON object, without simulating anything:
    /// what `coachnet scenarios` prints, so that a scenario's draws can be checked against their
    /// documented distribution and joined to how its episodes went. Draw it as
    /// [`reset`](Environment::reset) does, from [`Scenario::new(seed)`](Scenario::new), through
    /// one function that both call. `None` (the default): the environment does not say.
    fn describe_scenario(&self, seed: u64) -> Option<serde_json::Value> {
        let _ = seed;
        None
    }

    /// The stratum scenario `seed` falls in, for an environment whose scenario families declare
    /// a rare hard case (the terrain's hard blocks): what the `stratum` arm draws at a set share,
    /// and what the report splits training episodes and test failures by. It must be a pure
    /// function of the seed, drawn as [`reset`](Environment::reset) draws it. `None` (the
    /// default): the scenarios have no strata.
    fn scenario_stratum(&self, seed: u64) -> Option<Stratum> {
        let _ = seed;
        None
    }

    /// Whether a reset first puts a world that holds only this instance back as it was after
    /// its first step, so that no contact manifold or broad-phase state of the last episode
    /// survives into the next and a scenario seed always gives the same episode. On by default;
    /// an environment without colliders has nothing to forget and may turn it off.
    fn restores_world(&self) -> bool {
        true
    }

    /// What the environment reports of an instance beyond its observation, for Rerun and for
    /// evaluation ([`Readouts`]); `None` (the default) reports nothing more. A plain
    /// environment never implements it; the locomotion robots return themselves.
    fn readouts(&self) -> Option<&dyn Readouts<Self::Instance>> {
        None
    }
}

/// The optional part of an [`Environment`]: what it reports of one instance beyond its
/// observation. Rerun draws the bodies ([`visual`](Readouts::visual)), a scenario's scenery and
/// the pushes `actuate` applied; evaluation averages the forward distance and the reward's
/// terms. Every method has a default that reports nothing, so an implementation writes only
/// what its task has.
pub trait Readouts<I>: Send + Sync {
    /// What telemetry draws of an instance; `None` draws only its verdicts and outcomes.
    fn visual(&self, instance: &I) -> Option<Visual> {
        let _ = instance;
        None
    }

    /// The boxes the current scenario put in the instance's world (terrain), as `(centre, half
    /// extents)` in metres, world frame, for telemetry. Asked after every reset.
    fn scenery_boxes(&self, instance: &I) -> Vec<(Vec3, Vec3)> {
        let _ = instance;
        Vec::new()
    }

    /// The pushes `actuate` applied in this step, as `(point, impulse)` (m, N·s, world frame), for
    /// telemetry. Asked after every `actuate`.
    fn push_marks(&self, instance: &I, physics: &PhysicsView<'_>) -> Vec<(Vec3, Vec3)> {
        let _ = (instance, physics);
        Vec::new()
    }

    /// Forward progress along the task direction, in metres, for locomotion-like tasks; `None`
    /// for tasks without a notion of distance.
    fn forward_distance(&self, instance: &I) -> Option<f32> {
        let _ = instance;
        None
    }

    /// The names of the terms that the reward is the sum of (the reward components of a
    /// Gymnasium `info`), so that evaluation can say where a return comes from; empty for an
    /// environment that does not break its reward down.
    fn reward_term_names(&self) -> &'static [&'static str] {
        &[]
    }

    /// The current episode's sum of each reward term so far, in
    /// [`reward_term_names`](Readouts::reward_term_names) order (zeros after a reset).
    fn reward_terms<'a>(&self, instance: &'a I) -> &'a [f64] {
        let _ = instance;
        &[]
    }
}

/// The scenario families an environment takes from the config's `[scenario]` section: a serde
/// struct (one field per family, every key with a default, unknown keys refused) that the
/// factory parses, checks and writes back out with its defaults.
pub trait ScenarioFamilies:
    Serialize + DeserializeOwned + Default + Clone + Send + Sync + 'static
{
    /// Checks every value, naming its key (`scenario.<family>.<key>`); `config` is the whole
    /// run's, for a family that needs a setting of another section (a world per instance, say).
    fn validate(&self, config: &Config) -> Result<()>;

    /// The scenario distribution in words, for reports.
    fn describe(&self) -> String;
}
