//! Spawning the physics worlds of the instances, and stepping them in parallel.

use bevy::prelude::*;
use bevy_rapier3d::plugin::context::{
    DefaultRapierContext, RapierContextColliders, RapierContextEntityLink, RapierContextJoints,
    RapierContextSimulation, RapierRigidBodySet, SimulationToRenderTime,
};
use bevy_rapier3d::prelude::{Collider, RapierConfiguration, RigidBody, TimestepMode};
use bevy_rapier3d::rapier::dynamics::IntegrationParameters;
use bevy_rapier3d::rapier::geometry::SolverFlags;
use bevy_rapier3d::rapier::pipeline::{PairFilterContext, PhysicsHooks};

use crate::config::WorldLayout;
use crate::env::view::ContactInstance;
use crate::env::{EnvSpec, PhysicsSettings};

/// Rapier's own timers summed over every substep since the last reset, in seconds.
#[derive(Resource, Debug, Clone, Copy, Default, PartialEq)]
pub struct RapierTimers {
    /// Whole step.
    pub step: f64,
    /// Collision detection (broad and narrow phase).
    pub collision_detection: f64,
    /// Constraint resolution and position update.
    pub solver: f64,
    /// Island construction.
    pub islands: f64,
    /// Body and kinematics updates.
    pub update: f64,
    /// Substeps summed (over all contexts).
    pub substeps: u64,
}

/// Spawns the physics contexts for `n` instances and returns the world of each instance.
/// `ground_contact_frequency` (Hz) replaces the natural frequency of contacts against fixed
/// bodies where it is given.
pub fn spawn_worlds(
    commands: &mut Commands,
    spec: &EnvSpec,
    settings: &PhysicsSettings,
    ground_contact_frequency: Option<f32>,
    n: usize,
) -> Vec<Entity> {
    let mut integration_parameters = IntegrationParameters {
        num_solver_iterations: spec.solver_iterations,
        ..IntegrationParameters::default()
    };
    if let Some(frequency) = ground_contact_frequency {
        integration_parameters
            .static_contact_softness
            .natural_frequency = frequency;
    }
    let configuration = RapierConfiguration {
        gravity: Vec3::from_array(spec.gravity),
        ..RapierConfiguration::new(1.0)
    };
    let mut spawn = |index: usize| {
        let mut simulation = RapierContextSimulation::default();
        simulation.integration_parameters = integration_parameters;
        if settings.counters {
            simulation.pipeline.counters.enable();
        }
        let mut world = commands.spawn((
            Name::new(format!("physics world {index}")),
            simulation,
            configuration,
        ));
        if index == 0 {
            world.insert(DefaultRapierContext);
        }
        world.id()
    };
    match settings.layout {
        WorldLayout::Shared => {
            let world = spawn(0);
            vec![world; n]
        }
        WorldLayout::Separate => (0..n).map(&mut spawn).collect(),
    }
}

type ContextItems = (
    &'static mut RapierContextSimulation,
    &'static mut RapierContextColliders,
    &'static mut RapierContextJoints,
    &'static mut RapierRigidBodySet,
    &'static RapierConfiguration,
    &'static mut SimulationToRenderTime,
);

type ContextMut<'w> = (
    Mut<'w, RapierContextSimulation>,
    Mut<'w, RapierContextColliders>,
    Mut<'w, RapierContextJoints>,
    Mut<'w, RapierRigidBodySet>,
    &'w RapierConfiguration,
    Mut<'w, SimulationToRenderTime>,
);

/// The worker threads that step separate worlds: `threads - 1` of them, since the thread that
/// runs the schedule steps a share of the worlds itself.
#[derive(Resource)]
pub struct PhysicsPool(pub Option<rayon::ThreadPool>);

impl PhysicsPool {
    /// A pool for `threads` stepping threads in all (none for one).
    pub fn new(threads: usize) -> Self {
        let workers = threads.saturating_sub(1);
        PhysicsPool((workers > 0).then(|| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(workers)
                .thread_name(|i| format!("physics-{i}"))
                .build()
                .expect("physics thread pool")
        }))
    }
}

/// The contact filter of bodies that touch each other ([`ContactInstance`]): a pair of colliders
/// of two different instances never touches. Rapier asks it only for colliders with active
/// hooks, which only such bodies have; it keys them by the entity bevy_rapier stores as each
/// collider's user data.
struct SeparateInstances(bevy::platform::collections::HashMap<u64, usize>);

impl SeparateInstances {
    fn same_instance(&self, context: &PairFilterContext) -> bool {
        let instance = |handle| {
            let collider = context.colliders.get(handle)?;
            self.0.get(&(collider.user_data as u64))
        };
        match (instance(context.collider1), instance(context.collider2)) {
            (Some(a), Some(b)) => a == b,
            _ => true,
        }
    }
}

impl PhysicsHooks for SeparateInstances {
    fn filter_contact_pair(&self, context: &PairFilterContext) -> Option<SolverFlags> {
        self.same_instance(context)
            .then_some(SolverFlags::COMPUTE_IMPULSES)
    }

    fn filter_intersection_pair(&self, context: &PairFilterContext) -> bool {
        self.same_instance(context)
    }
}

/// Advances one context by a control step; returns rapier's timers when counting.
fn step_context(
    item: ContextMut<'_>,
    timestep: TimestepMode,
    time: &Time,
    counters: bool,
    hooks: &dyn PhysicsHooks,
) -> RapierTimers {
    let (mut sim, mut colliders, mut joints, mut bodies, config, mut render_time) = item;
    let TimestepMode::Fixed { dt, substeps } = timestep else {
        panic!("coachnet steps physics with a fixed timestep only");
    };
    // With counters on, substeps are taken one by one so that rapier's per-step timers can be
    // summed; the motion is identical (rapier's fixed mode runs the same loop).
    let (calls, mode) = if counters {
        (
            substeps,
            TimestepMode::Fixed {
                dt: dt / substeps as f32,
                substeps: 1,
            },
        )
    } else {
        (1, timestep)
    };
    let mut local = RapierTimers::default();
    for _ in 0..calls {
        sim.step_simulation(
            &mut colliders,
            &mut joints,
            &mut bodies,
            config.gravity,
            mode,
            None,
            hooks,
            time,
            &mut render_time,
            None,
        );
        if counters {
            let c = &sim.pipeline.counters;
            local.step += c.step_time.time().as_secs_f64();
            local.collision_detection += c.stages.collision_detection_time.time().as_secs_f64();
            local.solver += c.stages.solver_time.time().as_secs_f64();
            local.islands += c.stages.island_construction_time.time().as_secs_f64();
            local.update += c.stages.update_time.time().as_secs_f64();
            local.substeps += 1;
        }
    }
    local
}

/// Physics stage: advances every context by one control step (`substeps` rapier steps). Separate
/// worlds are shared out between `threads` threads (this one and the pool's), each taking the
/// next unstepped world when it is done with one. Worlds are independent, so who steps which
/// does not change the motion.
pub fn step_worlds(
    mut contexts: Query<ContextItems>,
    timestep: Res<TimestepMode>,
    time: Res<Time>,
    settings: Res<PhysicsSettings>,
    pool: Res<PhysicsPool>,
    mut timers: ResMut<RapierTimers>,
    touching: Query<(Entity, &ContactInstance)>,
) {
    // Environments whose bodies do not touch each other step with no hooks at all.
    let separate = (!touching.is_empty())
        .then(|| SeparateInstances(touching.iter().map(|(e, i)| (e.to_bits(), i.0)).collect()));
    let hooks: &dyn PhysicsHooks = match &separate {
        Some(separate) => separate,
        None => &(),
    };
    let timestep = *timestep;
    let time: &Time = &time;
    let counters = settings.counters;
    let items: Vec<ContextMut<'_>> = contexts.iter_mut().collect();
    let total = match (&pool.0, items.len()) {
        (Some(pool), n) if n > 1 => {
            // Every stepping thread takes the next world until none is left, so that worlds
            // that cost more this step (more contacts) do not hold a fixed share back.
            let queue = std::sync::Mutex::new(items.into_iter());
            let results = std::sync::Mutex::new(RapierTimers::default());
            let drain = || {
                let mut part = RapierTimers::default();
                loop {
                    let next = queue.lock().expect("world queue").next();
                    let Some(item) = next else { break };
                    accumulate(
                        &mut part,
                        step_context(item, timestep, time, counters, hooks),
                    );
                }
                accumulate(&mut results.lock().expect("timer lock"), part);
            };
            pool.in_place_scope(|scope| {
                for _ in 1..settings.threads.min(n) {
                    scope.spawn(|_| drain());
                }
                drain();
            });
            results.into_inner().expect("timer lock")
        }
        _ => {
            let mut part = RapierTimers::default();
            for item in items {
                accumulate(
                    &mut part,
                    step_context(item, timestep, time, counters, hooks),
                );
            }
            part
        }
    };
    if counters {
        accumulate(&mut timers, total);
    }
}

fn accumulate(total: &mut RapierTimers, part: RapierTimers) {
    total.step += part.step;
    total.collision_detection += part.collision_detection;
    total.solver += part.solver;
    total.islands += part.islands;
    total.update += part.update;
    total.substeps += part.substeps;
}

/// A rigid body, or a collider that is not a body's child, with no world link.
type UnlinkedBody = (
    Or<(With<RigidBody>, (With<Collider>, Without<ChildOf>))>,
    Without<RapierContextEntityLink>,
);

/// `PostStartup`: refuses a rigid body, or a collider that is not a body's child, spawned
/// without a world link. bevy_rapier would put it in the default context, which is instance 0's
/// world, where it would touch instance 0's bodies and no other's. An environment that spawns
/// its bodies through [`crate::env::InstanceBuilder`] never meets this.
pub fn refuse_unlinked_bodies(unlinked: Query<(Entity, Option<&Name>), UnlinkedBody>) -> Result {
    let names: Vec<String> = unlinked
        .iter()
        .map(|(entity, name)| name.map_or_else(|| format!("{entity}"), |n| format!("`{n}`")))
        .collect();
    if names.is_empty() {
        return Ok(());
    }
    Err(format!(
        "{} bod(ies) spawned without a physics world: {}. Spawn every body of an instance with \
         `RapierContextEntityLink(instance_world.0)` (its `InstanceWorld`), or through \
         `InstanceBuilder`, which links it",
        names.len(),
        names.join(", ")
    )
    .into())
}
