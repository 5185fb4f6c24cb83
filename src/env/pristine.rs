//! A physics world as it was after its first step, kept so that every reset starts from it.
//!
//! Writing joint coordinates, velocities and poses is not all of a reset: rapier also carries
//! narrow-phase state from one step to the next (contact manifolds with their warm-start
//! impulses, the order of contact pairs, the broad phase's tree). Left alone, that state makes an
//! episode depend on the episodes that ran before it in the same world, and a chaotic gait turns
//! that small difference into a different outcome. An environment whose instance owns a world
//! of its own therefore captures the world once, right after rapier's first step (taken at the
//! spawn pose, before any episode starts), and restores it at every reset before placing the
//! robot. The capture waits for that first step because rapier finishes setting a world up
//! there: it computes the bodies' mass properties from their colliders and inserts the colliders
//! in the broad phase. A world restored to its state before that step, then posed, explodes.
//!
//! The snapshot holds rapier's sets and the simulation's persistent parts. bevy_rapier's own maps
//! (entity to handle, last written transforms) are not touched: the handles do not change, and
//! the maps must keep describing the bevy side as it is now. The physics pipeline holds only
//! workspace that refers to the last step, so a restore replaces it with a fresh one.

use bevy::prelude::*;
use bevy_rapier3d::plugin::context::{
    RapierContextColliders, RapierContextJoints, RapierContextSimulation, RapierRigidBodySet,
};
use bevy_rapier3d::rapier::dynamics::{
    CCDSolver, ImpulseJointSet, IslandManager, MultibodyJointSet, RigidBodySet,
};
use bevy_rapier3d::rapier::geometry::{ColliderSet, DefaultBroadPhase, NarrowPhase};

/// The rapier state of one world after its first step. Kept on the world entity.
#[derive(Component, Clone)]
pub struct PristineWorld {
    bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    islands: IslandManager,
    broad_phase: DefaultBroadPhase,
    narrow_phase: NarrowPhase,
    ccd_solver: CCDSolver,
}

impl PristineWorld {
    /// Copies the world's current rapier state.
    pub fn capture(
        simulation: &RapierContextSimulation,
        colliders: &RapierContextColliders,
        joints: &RapierContextJoints,
        bodies: &RapierRigidBodySet,
    ) -> Self {
        PristineWorld {
            bodies: bodies.bodies.clone(),
            colliders: colliders.colliders.clone(),
            impulse_joints: joints.impulse_joints.clone(),
            multibody_joints: joints.multibody_joints.clone(),
            islands: simulation.islands.clone(),
            broad_phase: simulation.broad_phase.clone(),
            narrow_phase: simulation.narrow_phase.clone(),
            ccd_solver: simulation.ccd_solver.clone(),
        }
    }

    /// Puts the world back in the captured state. Bodies, colliders and joints must not have
    /// been added or removed since the capture (their handles index the captured sets).
    pub fn restore(
        &self,
        simulation: &mut RapierContextSimulation,
        colliders: &mut RapierContextColliders,
        joints: &mut RapierContextJoints,
        bodies: &mut RapierRigidBodySet,
    ) {
        bodies.bodies.clone_from(&self.bodies);
        colliders.colliders.clone_from(&self.colliders);
        joints.impulse_joints.clone_from(&self.impulse_joints);
        joints.multibody_joints.clone_from(&self.multibody_joints);
        simulation.islands.clone_from(&self.islands);
        simulation.broad_phase.clone_from(&self.broad_phase);
        simulation.narrow_phase.clone_from(&self.narrow_phase);
        simulation.ccd_solver.clone_from(&self.ccd_solver);
        // A fresh pipeline, keeping the counters (and whether they are on).
        let counters = std::mem::take(&mut simulation.pipeline).counters;
        simulation.pipeline.counters = counters;
    }
}
