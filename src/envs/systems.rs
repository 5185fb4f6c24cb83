//! The systems that run an [`Environment`]: spawning its instances, capturing their pristine
//! worlds, and Actuate, Observe and Reset for every instance.

use bevy::ecs::system::RunSystemOnce;
use bevy::prelude::*;
use bevy_rapier3d::plugin::context::{
    RapierContextColliders, RapierContextJoints, RapierContextSimulation, RapierRigidBodySet,
};
use bevy_rapier3d::prelude::{MultibodyJoint, RapierMultibodyJointHandle, RapierRigidBodyHandle};

use crate::config::WorldLayout;
use crate::env::environment::Environment;
use crate::env::pristine::PristineWorld;
use crate::env::spec::{
    Action, EnvInstance, ForwardDistance, InstanceWorld, Observation, PhysicsSettings,
    ResetRequest, RewardTerms, ScenarioMarks, StepOutcome,
};
use crate::env::view::{InstanceBuilder, PhysicsView};
use crate::episode::{Episode, is_running};
use crate::seed::Scenario;

/// The environment an App runs, as a resource.
#[derive(Resource)]
pub struct EnvironmentResource<E: Environment>(pub E);

/// What the environment keeps for one instance, on the instance entity.
#[derive(Component)]
pub struct InstanceState<T: Send + Sync + 'static>(pub T);

/// The bodies an instance spawned, in spawn order, on the instance entity.
#[derive(Component, Debug, Clone, PartialEq)]
pub struct InstanceBodies(pub Vec<Entity>);

type WorldSets = (
    &'static mut RapierRigidBodySet,
    &'static mut RapierContextJoints,
    &'static mut RapierContextColliders,
    &'static mut RapierContextSimulation,
    Option<&'static PristineWorld>,
);

/// `Startup`: spawns every instance's bodies, in instance order, into its world.
pub fn spawn_instances<E: Environment>(
    mut commands: Commands,
    env: Res<EnvironmentResource<E>>,
    instances: Query<(Entity, &EnvInstance, &InstanceWorld)>,
) {
    let mut rows: Vec<_> = instances.iter().collect();
    rows.sort_by_key(|(_, instance, _)| instance.index);
    let mut scenery = Vec::new();
    for (entity, instance, world) in rows {
        let mut builder =
            InstanceBuilder::new(&mut commands, instance.index, world.0, &mut scenery);
        let state = env.0.spawn(&mut builder);
        let bodies = builder.into_bodies();
        let readouts = env.0.readouts();
        let visual = readouts.and_then(|r| r.visual(&state));
        let distance = readouts.and_then(|r| r.forward_distance(&state));
        let terms = RewardTerms {
            names: readouts.map_or(&[], |r| r.reward_term_names()),
            sums: readouts
                .map_or(&[][..], |r| r.reward_terms(&state))
                .to_vec(),
        };
        let mut entity = commands.entity(entity);
        entity.insert((
            InstanceState(state),
            InstanceBodies(bodies),
            ScenarioMarks::default(),
        ));
        if let Some(distance) = distance {
            entity.insert(ForwardDistance(distance));
        }
        if !terms.names.is_empty() {
            entity.insert(terms);
        }
        if let Some(visual) = visual {
            entity.insert(visual);
        }
    }
}

/// Physics, after rapier's step: captures, once, each separate world (it holds exactly one
/// instance) as it is after its first step, which the spawned instance takes before any
/// episode starts. Rapier finishes setting a world up in that step (mass properties, broad
/// phase), so a world restored to this state and then posed behaves as a fresh one.
#[allow(clippy::type_complexity)]
pub fn capture_pristine_worlds(
    mut commands: Commands,
    settings: Res<PhysicsSettings>,
    instances: Query<(&InstanceWorld, &InstanceBodies)>,
    bodies: Query<(
        Has<RapierRigidBodyHandle>,
        Has<MultibodyJoint>,
        Has<RapierMultibodyJointHandle>,
    )>,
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
    for (world, simulation, colliders, joints, body_set) in &worlds {
        let mut members = instances.iter().filter(|(w, _)| w.0 == world);
        let (Some((_, parts)), None) = (members.next(), members.next()) else {
            continue;
        };
        let built = parts.0.iter().all(|&b| {
            bodies
                .get(b)
                .is_ok_and(|(body, joint, joint_built)| body && (!joint || joint_built))
        });
        if built {
            commands.entity(world).insert(PristineWorld::capture(
                simulation, colliders, joints, body_set,
            ));
        }
    }
}

/// Actuate: clears every instance body's forces and torques, then lets the environment add
/// this step's for each running instance. Rapier keeps user forces across the substeps of a
/// step, so they hold for exactly this control step.
#[allow(clippy::type_complexity)]
pub fn actuate<E: Environment>(
    env: Res<EnvironmentResource<E>>,
    mut instances: Query<(
        &InstanceState<E::Instance>,
        &InstanceBodies,
        &InstanceWorld,
        &Action,
        &Episode,
        &ResetRequest,
        &mut ScenarioMarks,
    )>,
    mut worlds: Query<WorldSets>,
) {
    for (state, parts, world, action, episode, reset, mut marks) in &mut instances {
        let Ok((mut bodies, mut joints, mut colliders, _, _)) = worlds.get_mut(world.0) else {
            continue;
        };
        let mut view = PhysicsView::new(&mut bodies, &mut joints, &mut colliders, None);
        for &body in &parts.0 {
            view.clear_forces(body);
        }
        if is_running(episode, reset) {
            env.0.actuate(&state.0, &action.0, &mut view);
            let pushes = env
                .0
                .readouts()
                .map_or_else(Vec::new, |r| r.push_marks(&state.0, &view));
            if !(pushes.is_empty() && marks.pushes.is_empty()) {
                marks.pushes = pushes;
            }
        } else if !marks.pushes.is_empty() {
            marks.pushes.clear();
        }
    }
}

/// Observe: the environment measures each running instance after the physics step. A step is
/// non-finite when the environment says so or its observation or reward holds a NaN or an
/// infinity; then the observation is left as it was.
#[allow(clippy::type_complexity)]
pub fn observe<E: Environment>(
    env: Res<EnvironmentResource<E>>,
    mut instances: Query<(
        &mut InstanceState<E::Instance>,
        &InstanceWorld,
        &Action,
        &Episode,
        &ResetRequest,
        &mut Observation,
        &mut StepOutcome,
        (Option<&mut ForwardDistance>, Option<&mut RewardTerms>),
    )>,
    mut worlds: Query<WorldSets>,
    mut scratch: Local<Vec<f32>>,
) {
    for (mut state, world, action, episode, reset, mut obs, mut outcome, progress) in &mut instances
    {
        if !is_running(episode, reset) {
            continue;
        }
        let Ok((mut bodies, mut joints, mut colliders, simulation, _)) = worlds.get_mut(world.0)
        else {
            continue;
        };
        let view = PhysicsView::new(&mut bodies, &mut joints, &mut colliders, Some(&simulation));
        scratch.clear();
        scratch.extend_from_slice(&obs.0);
        let measured = env.0.observe(&mut state.0, &action.0, &view, &mut scratch);
        match measured {
            Some(step) if step.reward.is_finite() && scratch.iter().all(|v| v.is_finite()) => {
                obs.0.copy_from_slice(&scratch);
                *outcome = StepOutcome {
                    reward: step.reward,
                    terminated: step.terminated,
                    non_finite: false,
                };
                record_progress(&env.0, &state.0, progress);
            }
            _ => {
                *outcome = StepOutcome {
                    reward: 0.0,
                    terminated: false,
                    non_finite: true,
                };
            }
        }
    }
}

/// Copies what the environment measures of the episode so far (forward distance, reward-term
/// sums) into the instance's components, for the episode bookkeeping to read when it ends.
fn record_progress<E: Environment>(
    env: &E,
    state: &E::Instance,
    (distance, terms): (Option<Mut<ForwardDistance>>, Option<Mut<RewardTerms>>),
) {
    let Some(readouts) = env.readouts() else {
        return;
    };
    if let (Some(mut distance), Some(d)) = (distance, readouts.forward_distance(state)) {
        distance.0 = d;
    }
    if let Some(mut terms) = terms {
        let sums = readouts.reward_terms(state);
        terms.sums.clear();
        terms.sums.extend_from_slice(sums);
    }
}

/// Reset: each instance whose reset is pending gets its world back as it was after its first
/// step (when the environment restores worlds and the world is the instance's own), then its
/// scenario from the seed. The request is cleared only once the environment's reset succeeds.
#[allow(clippy::type_complexity)]
pub fn reset<E: Environment>(
    env: Res<EnvironmentResource<E>>,
    mut instances: Query<(
        &mut InstanceState<E::Instance>,
        &InstanceWorld,
        &mut ResetRequest,
        &mut Observation,
        (Option<&mut ForwardDistance>, Option<&mut RewardTerms>),
        &mut ScenarioMarks,
    )>,
    mut worlds: Query<WorldSets>,
) {
    let restores = env.0.restores_world();
    for (mut state, world, mut request, mut obs, progress, mut marks) in &mut instances {
        let Some(seed) = request.0 else {
            continue;
        };
        let Ok((mut bodies, mut joints, mut colliders, mut simulation, pristine)) =
            worlds.get_mut(world.0)
        else {
            continue;
        };
        if restores && let Some(pristine) = pristine {
            pristine.restore(&mut simulation, &mut colliders, &mut joints, &mut bodies);
        }
        let mut view = PhysicsView::new(&mut bodies, &mut joints, &mut colliders, None);
        let mut scenario = Scenario::new(seed);
        if env
            .0
            .reset(&mut state.0, &mut scenario, &mut view, &mut obs.0)
            .is_ok()
        {
            request.0 = None;
            record_progress(&env.0, &state.0, progress);
            let boxes = env
                .0
                .readouts()
                .map_or_else(Vec::new, |r| r.scenery_boxes(&state.0));
            if !(boxes.is_empty() && marks.boxes.is_empty()) {
                marks.boxes = boxes;
            }
        }
    }
}

/// A function of an instance's environment state and physics, run outside the schedule.
pub type InstanceFn<E, R> =
    Box<dyn FnOnce(&E, &mut <E as Environment>::Instance, &mut PhysicsView<'_>) -> R + Send + Sync>;

/// Runs `f` on instance `instance` (an [`EnvInstance`] entity) outside the schedule, with a
/// view of its world that includes contacts: for tests and tools that set or read a state
/// directly. `None` if the instance or its world does not exist (yet).
pub fn with_instance<E: Environment, R: 'static>(
    world: &mut World,
    instance: Entity,
    f: InstanceFn<E, R>,
) -> Option<R> {
    world
        .run_system_once_with(run_on_instance::<E, R>, (instance, f))
        .ok()
        .flatten()
}

#[allow(clippy::type_complexity)]
fn run_on_instance<E: Environment, R: 'static>(
    In((instance, f)): In<(Entity, InstanceFn<E, R>)>,
    env: Res<EnvironmentResource<E>>,
    mut instances: Query<(&mut InstanceState<E::Instance>, &InstanceWorld)>,
    mut worlds: Query<WorldSets>,
) -> Option<R> {
    let (mut state, world) = instances.get_mut(instance).ok()?;
    let (mut bodies, mut joints, mut colliders, simulation, _) = worlds.get_mut(world.0).ok()?;
    let mut view = PhysicsView::new(&mut bodies, &mut joints, &mut colliders, Some(&simulation));
    Some(f(&env.0, &mut state.0, &mut view))
}
