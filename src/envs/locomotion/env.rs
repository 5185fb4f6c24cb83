//! [`Locomotion`]: one robot description as an [`Environment`].

use bevy::prelude::*;
use bevy_rapier3d::prelude::*;
use bevy_rapier3d::rapier::dynamics::JointAxesMask;

use crate::config::{ContactFlags, FrictionCombine};
use crate::env::view::{MassOverrides, overridden_mass_properties};
use crate::env::{
    EnvSpec, Environment, InstanceBuilder, Outcome, PhysicsView, Readouts, Stratum, Visual,
};
pub use crate::envs::locomotion::instance::{Robot, measure, place_robot};
use crate::envs::locomotion::measure::{
    REWARD_TERM_NAMES, RobotState, is_failure, observation, potential, reset_pose, reward_terms,
};
use crate::envs::locomotion::model::{CONTROL_DT, GROUND_FRICTION, RESET_NOISE, RobotModel};
use crate::envs::locomotion::robot::{JointKind, RobotDescription, RootJoint};
use crate::envs::locomotion::scenario::{
    BLOCK_HALF_WIDTH, ScenarioDraw, ScenarioRecord, draw_scenario, extra_observation_dim,
    height_scan, next_push_observation, scenario_stratum,
};
use crate::envs::locomotion::scenario_config::ScenarioConfig;
use crate::envs::locomotion::shapes::{body_collider, body_visual};
use crate::envs::systems::with_instance;
use crate::error::{Error, Result};
use crate::seed::Scenario;

/// A locomotion environment for one robot description, with its scenario families.
#[derive(Debug, Clone)]
pub struct Locomotion {
    /// The robot.
    pub model: RobotModel,
    /// What varies from scenario to scenario beyond Roboschool's reset.
    pub scenario: ScenarioConfig,
    /// When the observation's feet contact flags are measured.
    pub contact_flags: ContactFlags,
    /// How the bodies' friction and the ground's combine.
    pub friction_combine: FrictionCombine,
    /// Bullet's velocity damping of the robot's links, per second (0: none; see
    /// [`PhysicsView::add_link_damping`]).
    pub link_damping: f32,
}

impl Locomotion {
    /// The environment for `description`, with Roboschool's reset.
    pub fn new(description: RobotDescription) -> Self {
        Locomotion::with_scenario(description, ScenarioConfig::default())
    }

    /// The environment for `description` with the scenario families of `scenario`.
    pub fn with_scenario(description: RobotDescription, scenario: ScenarioConfig) -> Self {
        Locomotion {
            model: RobotModel::new(description),
            scenario,
            contact_flags: ContactFlags::CurrentStep,
            friction_combine: FrictionCombine::Max,
            link_damping: 0.0,
        }
    }

    /// The same environment with Bullet's velocity damping `k` (per second) on every link.
    pub fn with_link_damping(mut self, k: f32) -> Self {
        self.link_damping = k;
        self
    }

    /// The same environment combining every friction coefficient by `rule`.
    pub fn with_friction_combine(mut self, rule: FrictionCombine) -> Self {
        self.friction_combine = rule;
        self
    }

    /// Rapier's rule for [`Locomotion::friction_combine`], on every body, the ground and the
    /// terrain alike (rapier takes the higher-priority rule of a pair, so all must agree).
    fn combine_rule(&self) -> CoefficientCombineRule {
        match self.friction_combine {
            FrictionCombine::Max => CoefficientCombineRule::Max,
            FrictionCombine::Multiply => CoefficientCombineRule::Multiply,
        }
    }

    /// The same environment observing its feet's contacts as `flags` says.
    pub fn with_contact_flags(mut self, flags: ContactFlags) -> Self {
        self.contact_flags = flags;
        self
    }

    /// The spread of the reset's joint offsets, rad: Roboschool's unless the init family widens it.
    fn joint_spread(&self) -> f32 {
        if self.scenario.init.enabled {
            self.scenario.init.joint_spread
        } else {
            RESET_NOISE
        }
    }

    /// What a reset on scenario `seed` sets, drawn as the reset draws it.
    pub fn scenario_record(&self, seed: u64) -> ScenarioRecord {
        let mut scenario = Scenario::new(seed);
        let pose = reset_pose(&self.model, &mut scenario, self.joint_spread());
        ScenarioRecord {
            seed,
            joint_offsets: pose,
            stratum: scenario_stratum(&self.scenario, &Scenario::new(seed)),
            draw: draw_scenario(&self.scenario, &scenario),
        }
    }
}

/// Where terrain blocks wait before the first reset places them: far behind the start, below
/// the ground.
const PARKED_BLOCK: Vec3 = Vec3::new(-500.0, 0.0, -50.0);

impl Environment for Locomotion {
    type Instance = Robot;

    fn spec(&self) -> EnvSpec {
        let mut spec = self.model.spec();
        spec.observation_dim += extra_observation_dim(&self.scenario);
        spec
    }

    /// A ground box per world, a fixed anchor at the root's nominal origin, and the bodies
    /// (parents before children), each a capsule or a compound of capsules on its multibody
    /// joint: a planar root joint (slide x, slide z, hinge y) to the anchor, limited hinges
    /// below it. With the terrain family, the instance's own blocks, parked until the first
    /// reset places them.
    fn spawn(&self, builder: &mut InstanceBuilder<'_, '_, '_>) -> Robot {
        let combine_rule = self.combine_rule();
        let model = &self.model;
        let d = &model.description;
        let ground = builder.scenery(|| {
            (
                Name::new("ground"),
                Transform::from_xyz(0.0, 0.0, -0.5),
                Collider::cuboid(2000.0, 20.0, 0.5),
                Friction {
                    coefficient: GROUND_FRICTION,
                    combine_rule,
                },
            )
        });
        let root_origin = Vec3::from_array(d.root_origin);
        let anchor = builder.body((
            Name::new("anchor"),
            RigidBody::Fixed,
            Transform::from_translation(root_origin),
        ));
        let mut bodies = vec![Entity::PLACEHOLDER; d.bodies.len()];
        for &b in &model.order {
            let body = &d.bodies[b];
            let origin = model.body_origin[b];
            let collider = body_collider(body, origin);
            // A free root has no joint: it is the root of its multibody, floating.
            let joint = match model.parent_joint[b] {
                None if d.root_joint == RootJoint::Free => None,
                None => Some(MultibodyJoint::new(
                    anchor,
                    TypedJoint::GenericJoint(
                        GenericJointBuilder::new(
                            JointAxesMask::LIN_Y | JointAxesMask::ANG_X | JointAxesMask::ANG_Z,
                        )
                        .build(),
                    ),
                )),
                Some(j) => {
                    let joint = &d.joints[j];
                    let parent = d.body_index(&joint.parent).expect("validated");
                    let anchor_point = Vec3::from_array(joint.anchor);
                    let axis = Vec3::from_array(joint.axis).normalize();
                    let (anchor1, anchor2) = (
                        anchor_point - model.body_origin[parent],
                        anchor_point - origin,
                    );
                    let limits = joint
                        .limited
                        .then(|| joint.range.map(|end| joint.to_simulation(end)));
                    let typed: TypedJoint = match joint.kind {
                        JointKind::Hinge => {
                            let mut hinge = RevoluteJointBuilder::new(axis)
                                .local_anchor1(anchor1)
                                .local_anchor2(anchor2);
                            if let Some(limits) = limits {
                                hinge = hinge.limits(limits);
                            }
                            hinge.into()
                        }
                        JointKind::Slide => {
                            let mut slide = PrismaticJointBuilder::new(axis)
                                .local_anchor1(anchor1)
                                .local_anchor2(anchor2);
                            if let Some(limits) = limits {
                                slide = slide.limits(limits);
                            }
                            slide.into()
                        }
                    };
                    Some(MultibodyJoint::new(bodies[parent], typed))
                }
            };
            let density = body.density.unwrap_or(d.density);
            let overrides = body.mass_overrides(origin);
            let mass_properties = if overrides == MassOverrides::default() {
                ColliderMassProperties::Density(density)
            } else {
                ColliderMassProperties::MassProperties(MassProperties::from_rapier(
                    overridden_mass_properties(&*collider.raw, density, overrides),
                ))
            };
            let parts = (
                Name::new(body.name.clone()),
                RigidBody::Dynamic,
                Transform::from_translation(origin),
                collider,
                mass_properties,
                Friction {
                    coefficient: body.friction,
                    combine_rule,
                },
                Sleeping::disabled(),
            );
            bodies[b] = match joint {
                Some(joint) => builder.body((parts, joint)),
                None => builder.body(parts),
            };
        }
        let blocks = if self.scenario.terrain.enabled {
            self.scenario.terrain.blocks
        } else {
            0
        };
        let terrain = (0..blocks)
            .map(|k| {
                builder.instance_scenery((
                    Name::new(format!("terrain block {k}")),
                    Transform::from_translation(PARKED_BLOCK - Vec3::X * (3 * k) as f32),
                    Collider::cuboid(0.5, BLOCK_HALF_WIDTH, 0.5),
                    Friction {
                        coefficient: GROUND_FRICTION,
                        combine_rule,
                    },
                ))
            })
            .collect();
        Robot {
            bodies,
            anchor,
            ground,
            terrain,
            potential: 0.0,
            distance: 0.0,
            step: 0,
            reward_sums: [0.0; 5],
            draw: ScenarioDraw::default(),
            last_feet_contact: vec![false; model.feet.len()],
        }
    }

    /// Adds `+tau * axis` on each actuated joint's child and `-tau * axis` on its parent, with
    /// the axis turned by the parent's rotation (torques on a hinge, forces on a slide): `tau = power * gear * strength *
    /// clip(a, -1, 1)` (`strength` is the scenario's actuator scale, 1 without the dynamics
    /// family). A push due at this step adds `impulse / control_dt` on the torso, which rapier
    /// keeps over every substep of the step: the impulse, spread over one control period. With
    /// link damping, every body takes Bullet's drag for its velocities at the step's start.
    fn actuate(&self, robot: &Robot, action: &[f32], physics: &mut PhysicsView<'_>) {
        let strength = robot.draw.dynamics.strength;
        if self.link_damping > 0.0 {
            for &body in &robot.bodies {
                physics.add_link_damping(body, self.link_damping);
            }
        }
        for push in robot.draw.pushes.iter().filter(|p| p.step == robot.step) {
            physics.add_force(robot.bodies[self.model.root], push.impulse / CONTROL_DT);
        }
        for (k, joint) in self.model.actuated.iter().enumerate() {
            let tau = joint.max_torque * strength * action[k].clamp(-1.0, 1.0);
            let parent = robot.bodies[joint.parent];
            let child = robot.bodies[joint.child];
            let axis = physics
                .rotation(parent)
                .map_or(joint.axis, |rotation| rotation * joint.axis);
            match joint.kind {
                JointKind::Hinge => {
                    physics.add_torque(child, axis * tau);
                    physics.add_torque(parent, -axis * tau);
                }
                // Equal and opposite forces along the axis at one point, the child's centre of
                // mass: they push the slide and turn nothing.
                JointKind::Slide => physics.add_force_pair(child, parent, axis * tau),
            }
        }
    }

    fn observe(
        &self,
        robot: &mut Robot,
        action: &[f32],
        physics: &PhysicsView<'_>,
        obs: &mut [f32],
    ) -> Option<Outcome> {
        let model = &self.model;
        let state = measure(model, robot, physics)?;
        if !state.is_finite() {
            return None;
        }
        let failed = is_failure(model, &state);
        let terms = reward_terms(model, &state, action, robot.potential, failed);
        for (sum, term) in robot.reward_sums.iter_mut().zip(terms) {
            *sum += f64::from(term);
        }
        robot.potential = potential(&state);
        robot.distance = state.root.position[0];
        robot.step += 1;
        self.observe_state(robot, state, obs);
        Some(Outcome {
            reward: terms.iter().sum(),
            terminated: failed,
        })
    }

    /// Roboschool's `robot_specific_reset`: the root at its nominal pose with zero velocity,
    /// every actuated joint at a uniform offset in +/- 0.1 rad (clipped to its range) with zero
    /// velocity. Then what the scenario families draw: a wider spread and a torso velocity, the
    /// terrain blocks, the masses and frictions (set from the description's values times the
    /// scenario's scales, so nothing compounds from one episode to the next).
    fn reset(
        &self,
        robot: &mut Robot,
        scenario: &mut Scenario,
        physics: &mut PhysicsView<'_>,
        obs: &mut [f32],
    ) -> Result<()> {
        let model = &self.model;
        let pose = reset_pose(model, scenario, self.joint_spread());
        let draw = draw_scenario(&self.scenario, scenario);
        place_robot(model, robot, &pose, draw.torso_velocity, physics)?;
        if let Some(layout) = &draw.terrain {
            let origin = Vec3::new(model.description.root_origin[0], 0.0, 0.0);
            for (&entity, block) in robot.terrain.iter().zip(&layout.blocks) {
                let (center, half) = block.center_and_half_size();
                physics.place_box(entity, origin + center, half)?;
            }
        }
        if self.scenario.dynamics.enabled {
            self.scale_dynamics(robot, &draw, physics)?;
        }
        let state = measure(model, robot, physics)
            .ok_or_else(|| Error::Physics("robot not built yet".into()))?;
        robot.potential = potential(&state);
        robot.distance = 0.0;
        robot.step = 0;
        robot.reward_sums = [0.0; 5];
        robot.draw = draw;
        robot.last_feet_contact = vec![false; model.feet.len()];
        self.observe_state(robot, state, obs);
        Ok(())
    }

    fn describe_scenario(&self, seed: u64) -> Option<serde_json::Value> {
        Some(
            serde_json::to_value(self.scenario_record(seed)).expect("a scenario record serialises"),
        )
    }

    fn scenario_stratum(&self, seed: u64) -> Option<Stratum> {
        scenario_stratum(&self.scenario, &Scenario::new(seed))
    }

    fn readouts(&self) -> Option<&dyn Readouts<Robot>> {
        Some(self)
    }
}

/// The terrain and pushes for Rerun, and the distance and Roboschool's reward terms for
/// evaluation.
impl Readouts<Robot> for Locomotion {
    fn scenery_boxes(&self, robot: &Robot) -> Vec<(Vec3, Vec3)> {
        let origin = Vec3::new(self.model.description.root_origin[0], 0.0, 0.0);
        robot.draw.terrain.as_ref().map_or_else(Vec::new, |layout| {
            layout
                .blocks
                .iter()
                .map(|b| {
                    let (center, half) = b.center_and_half_size();
                    (origin + center, half)
                })
                .collect()
        })
    }

    fn push_marks(&self, robot: &Robot, physics: &PhysicsView<'_>) -> Vec<(Vec3, Vec3)> {
        let torso = robot.bodies[self.model.root];
        robot
            .draw
            .pushes
            .iter()
            .filter(|p| p.step == robot.step)
            .filter_map(|p| Some((physics.translation(torso)?, p.impulse)))
            .collect()
    }

    fn visual(&self, robot: &Robot) -> Option<Visual> {
        let model = &self.model;
        let d = &model.description;
        Some(Visual {
            bodies: model
                .order
                .iter()
                .map(|&b| {
                    let shapes = body_visual(&d.bodies[b], model.body_origin[b]);
                    (robot.bodies[b], d.bodies[b].name.clone(), shapes)
                })
                .collect(),
            tracked: robot.bodies[model.root],
        })
    }

    fn forward_distance(&self, robot: &Robot) -> Option<f32> {
        Some(robot.distance)
    }

    fn reward_term_names(&self) -> &'static [&'static str] {
        &REWARD_TERM_NAMES
    }

    fn reward_terms<'a>(&self, robot: &'a Robot) -> &'a [f64] {
        &robot.reward_sums
    }
}

impl Locomotion {
    /// Writes the observation of `state`, with the feet's contact flags of the step before in
    /// place of its own under [`ContactFlags::PreviousStep`], and keeps its contacts for the
    /// next step.
    fn observe_state(&self, robot: &mut Robot, mut state: RobotState, obs: &mut [f32]) {
        if self.contact_flags == ContactFlags::PreviousStep {
            let previous = std::mem::take(&mut robot.last_feet_contact);
            robot.last_feet_contact = std::mem::replace(&mut state.feet_contact, previous);
        }
        self.write_observation(robot, &state, obs);
    }

    /// Roboschool's observation, then the height scan (terrain family), the dynamics scales
    /// (dynamics family with `observe`) and the next push (push family with `observe`).
    fn write_observation(&self, robot: &Robot, state: &RobotState, obs: &mut [f32]) {
        let base = observation(&self.model, state);
        obs[..base.len()].copy_from_slice(&base);
        if obs.len() == base.len() {
            return;
        }
        let mut extra = Vec::with_capacity(obs.len() - base.len());
        if let Some(layout) = &robot.draw.terrain {
            height_scan(
                layout,
                &self.scenario.terrain,
                state.root.position[0],
                &mut extra,
            );
        }
        if self.scenario.dynamics.enabled && self.scenario.dynamics.observe {
            let d = robot.draw.dynamics;
            extra.extend_from_slice(&[d.mass, d.friction, d.strength]);
        }
        if self.scenario.push.enabled && self.scenario.push.observe {
            extra.extend_from_slice(&next_push_observation(&robot.draw.pushes, robot.step));
        }
        obs[base.len()..].copy_from_slice(&extra);
    }

    /// Every body's density and friction, the ground's and the terrain's friction: the
    /// description's values times the scenario's scales.
    fn scale_dynamics(
        &self,
        robot: &Robot,
        draw: &ScenarioDraw,
        physics: &mut PhysicsView<'_>,
    ) -> Result<()> {
        let d = &self.model.description;
        let scales = draw.dynamics;
        for (b, body) in d.bodies.iter().enumerate() {
            let entity = robot.bodies[b];
            let density = body.density.unwrap_or(d.density) * scales.mass;
            let overrides = body.mass_overrides(self.model.body_origin[b]);
            if overrides == MassOverrides::default() {
                physics.set_density(entity, density)?;
            } else {
                let scaled = MassOverrides {
                    mass: overrides.mass.map(|m| m * scales.mass),
                    inertia: overrides.inertia.map(|i| i * scales.mass),
                    ..overrides
                };
                physics.set_mass_properties(entity, density, scaled)?;
            }
            physics.set_friction(entity, body.friction * scales.friction)?;
        }
        for &entity in std::iter::once(&robot.ground).chain(&robot.terrain) {
            physics.set_friction(entity, GROUND_FRICTION * scales.friction)?;
        }
        Ok(())
    }
}

/// Puts instance `instance` in `joint_positions` with the root at its nominal pose, outside the
/// schedule (for tests and tools). Returns `false` if the robot does not exist yet.
pub fn force_pose(world: &mut World, instance: Entity, joint_positions: Vec<f32>) -> bool {
    with_instance::<Locomotion, bool>(
        world,
        instance,
        Box::new(move |env, robot, physics| {
            place_robot(&env.model, robot, &joint_positions, [0.0; 3], physics).is_ok()
        }),
    )
    .unwrap_or(false)
}

/// Measures instance `instance` outside the schedule, contacts included.
pub fn state_of(world: &mut World, instance: Entity) -> Option<RobotState> {
    with_instance::<Locomotion, Option<RobotState>>(
        world,
        instance,
        Box::new(|env, robot, physics| measure(&env.model, robot, physics)),
    )
    .flatten()
}
