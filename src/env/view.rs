//! What an [`Environment`](crate::env::environment::Environment) sees of the physics: an
//! [`InstanceBuilder`] at spawn, and a [`PhysicsView`] of the instance's own world at every
//! step and reset. Both speak in Bevy entities (the bodies the builder spawned); the rapier
//! handles, context sets and world links stay inside.

use bevy::prelude::*;
use bevy_rapier3d::plugin::context::{
    RapierContextColliders, RapierContextEntityLink, RapierContextJoints, RapierContextSimulation,
    RapierRigidBodySet,
};
use bevy_rapier3d::prelude::{ActiveHooks, CollisionGroups, Group};
use bevy_rapier3d::rapier::prelude::{Multibody, MultibodyJointHandle};

use crate::env::articulation::{
    ContextSetsMut, FreeRoot, JointState, read_joint, write_articulation, write_rooted_articulation,
};
use crate::error::{Error, Result};

/// Collision group of an instance's bodies: they collide with scenery only, never with each
/// other or with another instance's bodies.
pub const INSTANCE_GROUP: Group = Group::GROUP_1;
/// Collision group of a world's scenery (the ground): it collides with every instance's bodies.
pub const SCENERY_GROUP: Group = Group::GROUP_2;

/// Which of one instance's bodies touch each other, beside the scenery that every body touches.
///
/// Bodies belong to up to 16 contact sets of the environment's own numbering (`0..16`). Two
/// bodies of one instance touch when each is a member of a set the other `touches`, as rapier's
/// interaction groups test them. A body never touches another instance's bodies, in separate
/// worlds and in a shared one alike. A body spawned with [`InstanceBuilder::body`] is in no set
/// and touches the scenery alone.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BodyContacts {
    /// The sets the body is a member of, one bit per set.
    pub memberships: u16,
    /// The sets whose members it touches, one bit per set.
    pub touches: u16,
}

impl BodyContacts {
    /// A member of set `set` (`0..16`) that touches that set's other members: a ball and a
    /// plate both spawned with `BodyContacts::set(0)` touch each other.
    pub const fn set(set: u8) -> Self {
        let bit = 1u16 << (set & 15);
        BodyContacts {
            memberships: bit,
            touches: bit,
        }
    }

    /// The rapier collision groups of a body of the instance: its sets sit above the instance
    /// and scenery groups, so that a body in no set is grouped exactly as [`InstanceBuilder::body`]
    /// groups it.
    pub fn collision_groups(self) -> CollisionGroups {
        let sets = |bits: u16| Group::from_bits_truncate(u32::from(bits) << 2);
        CollisionGroups::new(
            INSTANCE_GROUP | sets(self.memberships),
            SCENERY_GROUP | sets(self.touches),
        )
    }
}

/// The instance a body spawned with [`BodyContacts`] belongs to. In a shared world the physics
/// stage filters every contact between two such bodies of different instances.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq)]
pub struct ContactInstance(pub usize);

/// Spawns the bodies of one instance into its own physics world.
///
/// Every entity spawned through it gets the instance's world link and its collision groups, so
/// no body can land in another instance's world and no contact crosses instances. Do not add
/// `RapierContextEntityLink` or `CollisionGroups` yourself: say which bodies touch each other
/// with [`InstanceBuilder::touching_body`] and [`BodyContacts`].
pub struct InstanceBuilder<'a, 'w, 's> {
    commands: &'a mut Commands<'w, 's>,
    index: usize,
    world: Entity,
    scenery: &'a mut Vec<(Entity, Entity)>,
    bodies: Vec<Entity>,
}

impl<'a, 'w, 's> InstanceBuilder<'a, 'w, 's> {
    /// A builder for instance `index` in `world`; `scenery` remembers each world's scenery
    /// entity across the instances of one App.
    pub(crate) fn new(
        commands: &'a mut Commands<'w, 's>,
        index: usize,
        world: Entity,
        scenery: &'a mut Vec<(Entity, Entity)>,
    ) -> Self {
        InstanceBuilder {
            commands,
            index,
            world,
            scenery,
            bodies: Vec::new(),
        }
    }

    /// The instance's index, `0..n_envs` (to lay instances out side by side for viewing, say).
    pub fn index(&self) -> usize {
        self.index
    }

    /// Spawns one body of the instance (a rigid body with its colliders, joint and mass
    /// properties, as bevy_rapier components) and returns its entity.
    pub fn body(&mut self, bundle: impl Bundle) -> Entity {
        let entity = self
            .commands
            .spawn((
                bundle,
                RapierContextEntityLink(self.world),
                CollisionGroups::new(INSTANCE_GROUP, SCENERY_GROUP),
            ))
            .id();
        self.bodies.push(entity);
        entity
    }

    /// Spawns one body of the instance that touches the instance's other bodies as `contacts`
    /// says (and the scenery), never another instance's. Its colliders are on its own entity, as
    /// for [`Self::body`]. Returns its entity.
    pub fn touching_body(&mut self, contacts: BodyContacts, bundle: impl Bundle) -> Entity {
        let entity = self
            .commands
            .spawn((
                bundle,
                RapierContextEntityLink(self.world),
                contacts.collision_groups(),
                ContactInstance(self.index),
                ActiveHooks::FILTER_CONTACT_PAIRS | ActiveHooks::FILTER_INTERSECTION_PAIR,
            ))
            .id();
        self.bodies.push(entity);
        entity
    }

    /// The scenery of the instance's world (the ground): spawned from `bundle` by the first
    /// instance of each world and shared by the others in a shared world. Returns its entity.
    pub fn scenery<B: Bundle>(&mut self, bundle: impl FnOnce() -> B) -> Entity {
        if let Some(&(_, entity)) = self.scenery.iter().find(|(w, _)| *w == self.world) {
            return entity;
        }
        let entity = self
            .commands
            .spawn((
                bundle(),
                RapierContextEntityLink(self.world),
                CollisionGroups::new(SCENERY_GROUP, INSTANCE_GROUP),
            ))
            .id();
        self.scenery.push((self.world, entity));
        entity
    }

    /// A fixed collider of this instance alone (terrain that its scenarios move): in the
    /// scenery's collision group, in the instance's world, and never shared with another
    /// instance. Only for instances with a world of their own (`physics.worlds = "separate"`):
    /// in a shared world every instance's bodies would touch it. Returns its entity.
    pub fn instance_scenery(&mut self, bundle: impl Bundle) -> Entity {
        self.commands
            .spawn((
                bundle,
                RapierContextEntityLink(self.world),
                CollisionGroups::new(SCENERY_GROUP, INSTANCE_GROUP),
            ))
            .id()
    }

    /// The bodies spawned so far, in spawn order.
    pub(crate) fn into_bodies(self) -> Vec<Entity> {
        self.bodies
    }
}

/// The pose and velocity of a free rigid body, in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BodyState {
    /// Position, m.
    pub translation: Vec3,
    /// Orientation.
    pub rotation: Quat,
    /// Linear velocity, m/s.
    pub linear_velocity: Vec3,
    /// Angular velocity, rad/s.
    pub angular_velocity: Vec3,
}

/// One instance's physics world, seen through the entities of its bodies.
pub struct PhysicsView<'a> {
    bodies: &'a mut RapierRigidBodySet,
    joints: &'a mut RapierContextJoints,
    colliders: &'a mut RapierContextColliders,
    simulation: Option<&'a RapierContextSimulation>,
}

impl<'a> PhysicsView<'a> {
    /// A view of one world; `simulation` is `None` where contacts are not those of the current
    /// state (right after a reset moved the bodies).
    pub(crate) fn new(
        bodies: &'a mut RapierRigidBodySet,
        joints: &'a mut RapierContextJoints,
        colliders: &'a mut RapierContextColliders,
        simulation: Option<&'a RapierContextSimulation>,
    ) -> Self {
        PhysicsView {
            bodies,
            joints,
            colliders,
            simulation,
        }
    }

    fn joint_handle(&self, body: Entity) -> Option<MultibodyJointHandle> {
        self.joints.entity2multibody_joint().get(&body).copied()
    }

    /// Whether rapier holds every one of `bodies` (it does from the first physics step on).
    pub fn has_bodies(&self, bodies: &[Entity]) -> bool {
        bodies
            .iter()
            .all(|b| self.bodies.entity2body().contains_key(b))
    }

    /// The state of the multibody joint that attaches `body` to its parent: coordinates and
    /// velocities of its free degrees of freedom. `None` if `body` has no such joint.
    pub fn joint(&self, body: Entity) -> Option<JointState> {
        read_joint(self.joints, self.joint_handle(body)?)
    }

    /// Sets the joints of one multibody (one articulated robot), as
    /// [`write_articulation`] does: each `(body, state, damping)` gives the joint attaching
    /// `body` its coordinates, velocities and per-DoF damping; the multibody's other joints
    /// keep their coordinates and get zero velocity. Link poses and colliders follow.
    pub fn set_joints(&mut self, targets: &[(Entity, JointState, f32)]) -> Result<()> {
        let handles = self.joint_targets(targets)?;
        write_articulation(
            ContextSetsMut {
                bodies: self.bodies,
                joints: self.joints,
                colliders: self.colliders,
            },
            &handles,
        )
    }

    /// [`set_joints`](Self::set_joints) for a robot whose root body floats free (no joint to
    /// the world): the root is put at `root` too ([`write_rooted_articulation`]).
    pub fn set_free_root_and_joints(
        &mut self,
        root: FreeRoot,
        targets: &[(Entity, JointState, f32)],
    ) -> Result<()> {
        let handles = self.joint_targets(targets)?;
        write_rooted_articulation(
            ContextSetsMut {
                bodies: self.bodies,
                joints: self.joints,
                colliders: self.colliders,
            },
            Some(root),
            &handles,
        )
    }

    fn joint_targets(
        &self,
        targets: &[(Entity, JointState, f32)],
    ) -> Result<Vec<(MultibodyJointHandle, JointState, f32)>> {
        targets
            .iter()
            .map(|&(body, state, damping)| {
                self.joint_handle(body)
                    .map(|handle| (handle, state, damping))
                    .ok_or_else(|| Error::Physics(format!("{body} has no multibody joint")))
            })
            .collect()
    }

    /// The multibody that `body`'s joint belongs to, and that joint's link in it.
    fn multibody_of(&mut self, body: Entity) -> Result<(&mut Multibody, usize)> {
        let handle = self
            .joint_handle(body)
            .ok_or_else(|| Error::Physics(format!("{body} has no multibody joint")))?;
        self.joints
            .multibody_joints
            .get_mut(handle)
            .ok_or_else(|| Error::Physics(format!("{body}'s joint is not in the world")))
    }

    /// Sets each `(body, stiffness, rest)`: a spring on the one degree of freedom of the
    /// multibody joint attaching `body` to its parent, `-stiffness * (q - rest)` (N·m/rad and
    /// rad, or N/m and m on a slider), which rapier integrates implicitly. A reset that
    /// rebuilds the joint ([`set_joints`](Self::set_joints)) clears it, so set it after.
    pub fn set_joint_springs(&mut self, targets: &[(Entity, f32, f32)]) -> Result<()> {
        for &(body, stiffness, rest) in targets {
            if !(stiffness.is_finite() && stiffness >= 0.0 && rest.is_finite()) {
                return Err(Error::NonFinite(format!(
                    "spring {stiffness} towards {rest} of {body}"
                )));
            }
            let (multibody, link_id) = self.multibody_of(body)?;
            let joint = &mut multibody
                .link_mut(link_id)
                .expect("link of a live joint")
                .joint;
            if joint.ndofs() != 1 {
                return Err(Error::Physics(format!(
                    "{body}'s joint has {} degrees of freedom: a spring takes one",
                    joint.ndofs()
                )));
            }
            let axis = (!joint.data.locked_axes.bits()).trailing_zeros() as usize;
            joint.set_spring(axis, stiffness, rest);
        }
        Ok(())
    }

    /// Sets each `(body, armature)`: the reflected rotor inertia (kg·m², or kg on a slider) of
    /// every degree of freedom of the multibody joint attaching `body` to its parent, added to
    /// that joint's own entry of the mass matrix.
    pub fn set_armature(&mut self, targets: &[(Entity, f32)]) -> Result<()> {
        for &(body, armature) in targets {
            if !armature.is_finite() || armature < 0.0 {
                return Err(Error::NonFinite(format!("armature {armature} of {body}")));
            }
            let (multibody, link_id) = self.multibody_of(body)?;
            let link = multibody.link(link_id).expect("link of a live joint");
            let (offset, dofs) = (link.assembly_id(), link.joint.ndofs());
            for entry in multibody.armature_mut().rows_mut(offset, dofs).iter_mut() {
                *entry = armature;
            }
        }
        Ok(())
    }

    fn body(&self, body: Entity) -> Option<&bevy_rapier3d::rapier::dynamics::RigidBody> {
        let handle = self.bodies.entity2body().get(&body)?;
        self.bodies.bodies.get(*handle)
    }

    fn body_mut(
        &mut self,
        body: Entity,
    ) -> Option<&mut bevy_rapier3d::rapier::dynamics::RigidBody> {
        let handle = *self.bodies.entity2body().get(&body)?;
        self.bodies.bodies.get_mut(handle)
    }

    /// Position of `body`'s frame, m.
    pub fn translation(&self, body: Entity) -> Option<Vec3> {
        self.body(body).map(|b| b.translation())
    }

    /// Orientation of `body`'s frame.
    pub fn rotation(&self, body: Entity) -> Option<Quat> {
        self.body(body).map(|b| *b.rotation())
    }

    /// Linear velocity of `body`, m/s.
    pub fn linear_velocity(&self, body: Entity) -> Option<Vec3> {
        self.body(body).map(|b| b.linvel())
    }

    /// Angular velocity of `body`, rad/s.
    pub fn angular_velocity(&self, body: Entity) -> Option<Vec3> {
        self.body(body).map(|b| b.angvel())
    }

    /// Adds `force` (N, world frame, at the centre of mass) for this control step.
    pub fn add_force(&mut self, body: Entity, force: Vec3) {
        if let Some(b) = self.body_mut(body) {
            b.add_force(force, false);
        }
    }

    /// Adds `force` (N, world frame) on `body` and `-force` on `other`, both at `body`'s centre
    /// of mass, for this control step: a push between the two that turns neither about that
    /// point (a slide joint's actuator).
    pub fn add_force_pair(&mut self, body: Entity, other: Entity, force: Vec3) {
        let Some(point) = self.body(body).map(|b| b.center_of_mass()) else {
            return;
        };
        if let Some(b) = self.body_mut(body) {
            b.add_force(force, false);
        }
        if let Some(b) = self.body_mut(other) {
            b.add_force_at_point(-force, point, false);
        }
    }

    /// Adds Bullet's velocity damping of an articulated link to `body` for this control step:
    /// a force `-m v (k + k |v|)` at its centre of mass and a torque `-I w (k + k |w|)`, for its
    /// mass `m`, world inertia `I` and its velocities `v` (m/s) and `w` (rad/s) now, `k` per
    /// second. Bullet recomputes it every substep from the substep's velocities; here it is
    /// held over the control step, a relative difference of about `k * control period` in a
    /// force that is itself a few percent of the motion's.
    pub fn add_link_damping(&mut self, body: Entity, k: f32) {
        let Some(b) = self.body_mut(body) else {
            return;
        };
        let inertia = b
            .mass_properties()
            .local_mprops
            .reconstruct_inertia_matrix();
        let rotation = bevy::math::Mat3::from_quat(*b.rotation());
        let world_inertia = rotation * inertia * rotation.transpose();
        let (force, torque) = link_damping(b.mass(), world_inertia, b.linvel(), b.angvel(), k);
        b.add_force(force, false);
        b.add_torque(torque, false);
    }

    /// Adds `torque` (N·m, world frame) for this control step.
    pub fn add_torque(&mut self, body: Entity, torque: Vec3) {
        if let Some(b) = self.body_mut(body) {
            b.add_torque(torque, false);
        }
    }

    /// Clears the forces and torques added to `body` (the framework does it before Actuate).
    pub(crate) fn clear_forces(&mut self, body: Entity) {
        if let Some(b) = self.body_mut(body) {
            b.reset_forces(false);
            b.reset_torques(false);
        }
    }

    /// Places a free body: its pose and velocities, with its colliders moved along.
    pub fn set_body_state(&mut self, body: Entity, state: BodyState) -> Result<()> {
        let b = self
            .body_mut(body)
            .ok_or_else(|| Error::Physics(format!("{body} is not a rigid body of this world")))?;
        b.set_translation(state.translation, false);
        b.set_rotation(state.rotation, false);
        b.set_linvel(state.linear_velocity, false);
        b.set_angvel(state.angular_velocity, false);
        self.bodies
            .propagate_modified_body_positions_to_colliders(self.colliders);
        Ok(())
    }

    fn collider_mut(
        &mut self,
        entity: Entity,
    ) -> Result<&mut bevy_rapier3d::rapier::geometry::Collider> {
        let handle = *self
            .colliders
            .entity2collider()
            .get(&entity)
            .ok_or_else(|| Error::Physics(format!("{entity} has no collider in this world")))?;
        self.colliders
            .colliders
            .get_mut(handle)
            .ok_or_else(|| Error::Physics(format!("{entity}'s collider is gone")))
    }

    /// Makes the fixed collider of `entity` a box of half extents `half_size` (m) centred at
    /// `center` (m, world frame), axis-aligned.
    pub fn place_box(&mut self, entity: Entity, center: Vec3, half_size: Vec3) -> Result<()> {
        let collider = self.collider_mut(entity)?;
        collider.set_shape(bevy_rapier3d::rapier::geometry::SharedShape::cuboid(
            half_size.x,
            half_size.y,
            half_size.z,
        ));
        collider.set_translation(center);
        Ok(())
    }

    /// The friction coefficient of `entity`'s collider.
    pub fn friction(&self, entity: Entity) -> Option<f32> {
        let handle = self.colliders.entity2collider().get(&entity)?;
        self.colliders.colliders.get(*handle).map(|c| c.friction())
    }

    /// Sets the friction coefficient of `entity`'s collider.
    pub fn set_friction(&mut self, entity: Entity, coefficient: f32) -> Result<()> {
        self.collider_mut(entity)?.set_friction(coefficient);
        Ok(())
    }

    /// The density of `entity`'s collider, kg/m^3 (its body's mass follows from it).
    pub fn density(&self, entity: Entity) -> Option<f32> {
        let handle = self.colliders.entity2collider().get(&entity)?;
        self.colliders.colliders.get(*handle).map(|c| c.density())
    }

    /// Sets the density of `entity`'s collider, kg/m^3; rapier recomputes the body's mass and
    /// inertia before the next step.
    pub fn set_density(&mut self, entity: Entity, density: f32) -> Result<()> {
        self.collider_mut(entity)?.set_density(density);
        Ok(())
    }

    /// Sets `entity`'s collider to its shape's mass properties at `density` (kg/m^3), with
    /// `overrides` in place of the shape's ([`overridden_mass_properties`]).
    pub fn set_mass_properties(
        &mut self,
        entity: Entity,
        density: f32,
        overrides: MassOverrides,
    ) -> Result<()> {
        let collider = self.collider_mut(entity)?;
        let props = overridden_mass_properties(collider.shape(), density, overrides);
        collider.set_mass_properties(props);
        Ok(())
    }

    /// Sets `entity`'s collider's contact skin, m: contacts hold it this far off what it
    /// touches (MuJoCo's geom `margin`).
    pub fn set_contact_skin(&mut self, entity: Entity, skin: f32) -> Result<()> {
        if !(skin.is_finite() && skin >= 0.0) {
            return Err(Error::NonFinite(format!("contact skin {skin} of {entity}")));
        }
        self.collider_mut(entity)?.set_contact_skin(skin);
        Ok(())
    }

    /// The entities whose colliders touch `body`'s collider now (contact pairs with an active
    /// contact). Empty right after a reset, until the next physics step computes contacts.
    pub fn contacts(&self, body: Entity) -> impl Iterator<Item = Entity> + '_ {
        let handle = self
            .simulation
            .and_then(|_| self.colliders.entity2collider().get(&body).copied());
        self.simulation
            .zip(handle)
            .into_iter()
            .flat_map(move |(simulation, handle)| {
                simulation
                    .narrow_phase
                    .contact_pairs_with(handle)
                    .filter(|pair| pair.has_any_active_contact())
                    .filter_map(move |pair| {
                        let other = if pair.collider1 == handle {
                            pair.collider2
                        } else {
                            pair.collider1
                        };
                        self.colliders.collider_entity(other)
                    })
            })
    }
}

/// A body's own mass figures, each in place of its shape's where given: what a simulator or a
/// file reports for a link whose mass is not its geometry's (PyBullet's, say).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MassOverrides {
    /// Mass, kg.
    pub mass: Option<f32>,
    /// Centre of mass in the collider's frame, m.
    pub center: Option<Vec3>,
    /// Principal moments of inertia about the centre of mass, along the collider's axes, kg·m².
    pub inertia: Option<Vec3>,
}

/// The mass properties of `shape` at `density` (kg/m^3) with `overrides` in place of the
/// shape's own: a mass alone scales the shape's moments with it, a centre alone moves the
/// shape's moments there unchanged, and given moments lie along the collider's axes.
pub fn overridden_mass_properties(
    shape: &dyn bevy_rapier3d::parry::shape::Shape,
    density: f32,
    overrides: MassOverrides,
) -> bevy_rapier3d::rapier::dynamics::MassProperties {
    use bevy_rapier3d::rapier::dynamics::MassProperties;
    let own = shape.mass_properties(density);
    let mass = overrides.mass.unwrap_or(own.mass());
    let scale = if own.mass() > 0.0 {
        mass / own.mass()
    } else {
        1.0
    };
    let center = overrides.center.unwrap_or(own.local_com);
    match overrides.inertia {
        Some(inertia) => MassProperties::new(center, mass, inertia),
        None => MassProperties::with_principal_inertia_frame(
            center,
            mass,
            own.principal_inertia() * scale,
            own.principal_inertia_local_frame,
        ),
    }
}

/// Bullet's velocity damping of an articulated link of mass `mass` (kg) and world inertia
/// `inertia` (kg·m², about its centre of mass) moving at `v` (m/s) and turning at `w`
/// (rad/s), with coefficient `k` (per second): the force `-m v (k + k |v|)` (N) and the torque
/// `-I w (k + k |w|)` (N·m), linear and quadratic in the speeds with one coefficient, as
/// Bullet's `btMultiBody` applies its linear and angular damping to every link.
pub fn link_damping(mass: f32, inertia: Mat3, v: Vec3, w: Vec3, k: f32) -> (Vec3, Vec3) {
    (
        -mass * v * (k + k * v.length()),
        -(inertia * w) * (k + k * w.length()),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use bevy_rapier3d::prelude::Collider;

    /// m = 2 kg at v = (3, 0, 4) m/s (|v| = 5) with k = 0.04: -2 (3, 0, 4) (0.04 + 0.2) =
    /// (-1.44, 0, -1.92) N. I = diag(1, 2, 3) at w = (0, 2, 0) rad/s: -(0, 4, 0) (0.04 + 0.08)
    /// = (0, -0.48, 0) N·m. At rest, nothing.
    #[test]
    fn bullets_link_damping_by_hand() {
        let inertia = Mat3::from_diagonal(Vec3::new(1.0, 2.0, 3.0));
        let v = Vec3::new(3.0, 0.0, 4.0);
        let (force, torque) = link_damping(2.0, inertia, v, Vec3::new(0.0, 2.0, 0.0), 0.04);
        assert!(
            (force - Vec3::new(-1.44, 0.0, -1.92)).length() < 1e-6,
            "{force}"
        );
        assert!(
            (torque - Vec3::new(0.0, -0.48, 0.0)).length() < 1e-6,
            "{torque}"
        );
        let (force, torque) = link_damping(2.0, inertia, Vec3::ZERO, Vec3::ZERO, 0.04);
        assert_eq!((force, torque), (Vec3::ZERO, Vec3::ZERO));
    }

    /// A capsule of radius 0.05 m and segment 0.4 m at 1000 kg/m^3 keeps its mass,
    /// 1000 (pi 0.05^2 0.4 + 4/3 pi 0.05^3) = 3.6652 kg, and its centre, and takes the moments
    /// it is given; a mass of 10 kg alone scales its own moments by 10 / 3.6652, and a centre
    /// alone moves them unchanged.
    #[test]
    fn given_figures_replace_the_shapes_and_keep_the_rest() {
        let capsule = Collider::capsule(Vec3::new(0.0, 0.0, 0.3), Vec3::new(0.0, 0.0, 0.7), 0.05);
        let given = |overrides| overridden_mass_properties(&*capsule.raw, 1000.0, overrides);
        let inertia = Vec3::new(0.11264, 0.11264, 0.01979);
        let props = given(MassOverrides {
            inertia: Some(inertia),
            ..MassOverrides::default()
        });
        assert!((props.mass() - 3.6652).abs() < 1e-4, "{}", props.mass());
        assert!((props.local_com - Vec3::new(0.0, 0.0, 0.5)).length() < 1e-6);
        let moments = props.principal_inertia();
        assert!((moments - inertia).length() < 1e-6, "{moments}");
        let own = capsule.raw.mass_properties(1000.0);
        assert!((own.principal_inertia() - moments).length() > 0.01);
        let heavy = given(MassOverrides {
            mass: Some(10.0),
            ..MassOverrides::default()
        });
        assert_eq!(heavy.mass(), 10.0);
        let scaled = own.principal_inertia() * (10.0 / own.mass());
        assert!((heavy.principal_inertia() - scaled).length() < 1e-5);
        assert!((heavy.local_com - own.local_com).length() < 1e-6);
        let moved = given(MassOverrides {
            center: Some(Vec3::ZERO),
            ..MassOverrides::default()
        });
        assert_eq!(moved.local_com, Vec3::ZERO);
        assert!((moved.principal_inertia() - own.principal_inertia()).length() < 1e-6);
        assert!((moved.mass() - own.mass()).abs() < 1e-6);
    }
}
