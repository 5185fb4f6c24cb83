//! Reading and writing the reduced coordinates of rapier multibodies.
//!
//! Environments built from multibody joints read their state (joint positions and velocities)
//! straight from rapier's reduced coordinates, and reset it the way rapier needs it: write the
//! joint coordinates, set the generalised velocities, run forward kinematics, write the link
//! poses back to the rigid bodies and move their colliders (moving only the bodies leaves
//! phantom contacts behind).

use bevy_rapier3d::plugin::context::{
    RapierContextColliders, RapierContextJoints, RapierRigidBodySet,
};
use bevy_rapier3d::rapier::prelude::{MultibodyJoint, MultibodyJointHandle};

use crate::error::{Error, Result};

/// Position and velocity of each free degree of freedom of one multibody joint, in rapier's
/// order: the free linear axes (x, y, z of the joint frame), then the free angular axes.
/// Only the first `dofs` entries are meaningful (at most 3 for the joints used here).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct JointState {
    /// Number of free degrees of freedom.
    pub dofs: usize,
    /// Joint coordinates: metres for linear axes, radians for angular axes.
    pub position: [f32; 3],
    /// Joint velocities: m/s and rad/s.
    pub velocity: [f32; 3],
}

impl JointState {
    /// A one-degree-of-freedom state (a hinge or a slider).
    pub fn single(position: f32, velocity: f32) -> Self {
        JointState {
            dofs: 1,
            position: [position, 0.0, 0.0],
            velocity: [velocity, 0.0, 0.0],
        }
    }
}

/// The free coordinates of a joint, in rapier's free-axis order.
fn free_coordinates(joint: &MultibodyJoint) -> ([f32; 3], usize) {
    let locked = joint.data.locked_axes.bits();
    let coords = joint.coords();
    let mut out = [0.0; 3];
    let mut n = 0;
    for (axis, &coord) in coords.iter().enumerate() {
        if locked & (1 << axis) == 0 && n < 3 {
            out[n] = coord;
            n += 1;
        }
    }
    (out, n)
}

/// Reads the state of the multibody joint `handle`. `None` if rapier does not know the handle
/// (for instance before the physics stage has created the joint).
pub fn read_joint(
    joints: &RapierContextJoints,
    handle: MultibodyJointHandle,
) -> Option<JointState> {
    let (multibody, link_id) = joints.multibody_joints.get(handle)?;
    let link = multibody.link(link_id)?;
    let (position, dofs) = free_coordinates(&link.joint);
    let velocities = multibody.joint_velocity(link);
    let mut velocity = [0.0; 3];
    for (k, v) in velocity.iter_mut().enumerate().take(dofs) {
        *v = velocities[k];
    }
    Some(JointState {
        dofs,
        position,
        velocity,
    })
}

/// The three rapier sets of one physics context, borrowed mutably together.
pub struct ContextSetsMut<'a> {
    /// Rigid bodies.
    pub bodies: &'a mut RapierRigidBodySet,
    /// Impulse and multibody joints.
    pub joints: &'a mut RapierContextJoints,
    /// Colliders.
    pub colliders: &'a mut RapierContextColliders,
}

/// Sets the state of the joints of one multibody and makes rapier consistent with it.
///
/// `targets` lists `(joint, state, damping)`; all joints must belong to the same multibody (one
/// articulated robot). Each listed joint gets the given coordinates and velocities, even if its
/// current coordinates are not finite (the joint's coordinates are rebuilt from zero). Joints of
/// the multibody that are not listed keep their coordinates and get zero velocity. `damping`
/// replaces rapier's default per-DoF damping (0.1 on angular DoFs) for that joint's DoFs, in
/// N·m·s/rad (N·s/m for sliders); unlisted joints get zero damping.
pub fn write_articulation(
    sets: ContextSetsMut<'_>,
    targets: &[(MultibodyJointHandle, JointState, f32)],
) -> Result<()> {
    write_rooted_articulation(sets, None, targets)
}

/// The pose and velocity a free-floating multibody's root (a dynamic root body, with no joint
/// to the world) is given, in the world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FreeRoot {
    /// Position of the root body's frame, m.
    pub translation: bevy::math::Vec3,
    /// Orientation of the root body's frame.
    pub rotation: bevy::math::Quat,
    /// Linear velocity, m/s.
    pub linear_velocity: bevy::math::Vec3,
    /// Angular velocity, rad/s.
    pub angular_velocity: bevy::math::Vec3,
}

/// [`write_articulation`], and where `root` is given, the multibody's free-floating root put
/// at that pose and velocity (its six degrees of freedom rebuilt from zero, as the joints').
/// An error if the multibody's root is not free.
pub fn write_rooted_articulation(
    sets: ContextSetsMut<'_>,
    root: Option<FreeRoot>,
    targets: &[(MultibodyJointHandle, JointState, f32)],
) -> Result<()> {
    let Some((first, _, _)) = targets.first() else {
        return Ok(());
    };
    let unknown = || Error::NonFinite("articulation reset: unknown joint handle".into());
    let root_body = sets
        .joints
        .multibody_joints
        .get(*first)
        .map(|(mb, _)| mb.root().rigid_body_handle())
        .ok_or_else(unknown)?;
    let ndofs = sets
        .joints
        .multibody_joints
        .get(*first)
        .map(|(mb, _)| mb.ndofs())
        .ok_or_else(unknown)?;
    let mut displacement = vec![0.0; ndofs];
    let mut velocity = vec![0.0; ndofs];
    let mut damping = vec![0.0; ndofs];
    for (handle, target, joint_damping) in targets {
        let (multibody, link_id) = sets
            .joints
            .multibody_joints
            .get_mut(*handle)
            .ok_or_else(unknown)?;
        if multibody.root().rigid_body_handle() != root_body {
            return Err(Error::InvalidConfig(
                "write_articulation: all joints must belong to one multibody".into(),
            ));
        }
        let link = multibody.link_mut(link_id).expect("link of a live joint");
        let dofs = link.joint.ndofs();
        if dofs != target.dofs {
            return Err(Error::Dimension {
                what: "joint degrees of freedom".into(),
                expected: dofs,
                got: target.dofs,
            });
        }
        // Rebuild the joint at zero coordinates, so that the displacement below lands exactly on
        // the target whatever the current (possibly non-finite) coordinates are.
        link.joint = MultibodyJoint::new(link.joint.data, link.joint.kinematic);
        let offset = link.assembly_id();
        for k in 0..dofs {
            if !target.position[k].is_finite() || !target.velocity[k].is_finite() {
                return Err(Error::NonFinite("articulation reset target".into()));
            }
            displacement[offset + k] = target.position[k];
            velocity[offset + k] = target.velocity[k];
            damping[offset + k] = *joint_damping;
        }
    }
    let (multibody, _) = sets
        .joints
        .multibody_joints
        .get_mut(*first)
        .expect("checked above");
    if let Some(root) = root {
        let link = multibody.root_mut();
        if link.joint.ndofs() != 6 {
            return Err(Error::InvalidConfig(
                "write_rooted_articulation: the multibody's root is not free".into(),
            ));
        }
        let state = [
            root.translation,
            root.rotation.to_scaled_axis(),
            root.linear_velocity,
            root.angular_velocity,
        ];
        if !state.iter().all(|v| v.is_finite()) {
            return Err(Error::NonFinite("free root reset target".into()));
        }
        // A free joint's pose is its coordinates then its rotation: rebuilt at the identity,
        // one displacement puts it at the target.
        link.joint = MultibodyJoint::new(link.joint.data, link.joint.kinematic);
        let offset = link.assembly_id();
        displacement[offset..offset + 3].copy_from_slice(&state[0].to_array());
        displacement[offset + 3..offset + 6].copy_from_slice(&state[1].to_array());
        velocity[offset..offset + 3].copy_from_slice(&state[2].to_array());
        velocity[offset + 3..offset + 6].copy_from_slice(&state[3].to_array());
    }
    multibody.apply_displacements(&displacement);
    multibody
        .generalized_velocity_mut()
        .copy_from_slice(&velocity);
    multibody.damping_mut().copy_from_slice(&damping);
    multibody.forward_kinematics(&sets.bodies.bodies, false);
    multibody.update_rigid_bodies(&mut sets.bodies.bodies, true);
    if let Some(root) = root {
        // The link poses follow the coordinates, the root body's velocity does not until a step.
        let handle = multibody.root().rigid_body_handle();
        if let Some(body) = sets.bodies.bodies.get_mut(handle) {
            body.set_linvel(root.linear_velocity, false);
            body.set_angvel(root.angular_velocity, false);
        }
    }
    sets.bodies
        .propagate_modified_body_positions_to_colliders(sets.colliders);
    Ok(())
}
