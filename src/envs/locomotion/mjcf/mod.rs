//! Robots from MJCF files (MuJoCo's XML), the format Gymnasium's and pybullet_data's
//! locomotion robots come in, as [`RobotDescription`]s.
//!
//! The subset read is what a locomotion robot needs:
//! - `<compiler>`: `angle` (`degree`, MuJoCo's default, or `radian`), `inertiafromgeom`
//!   (`true` or `auto`: masses and inertias come from the geoms), `coordinate` (`local`, or
//!   `global`: every position a world position, and the planar root's hinge, where the rules
//!   read the torso, at the root body's centre of mass, where PyBullet reads such a torso),
//!   `autolimits` and `settotalmass` (every density scaled by one factor);
//! - `<option>`'s `gravity` and `timestep` (the longest physics substep); its `integrator` is
//!   read and left to rapier's own semi-implicit Euler;
//! - `<default>` classes, nested, with `class` and `childclass`;
//! - bodies with `pos` (unrotated), named or not (an unnamed one takes its parent's name and
//!   its place in the file); the root on MuJoCo's planar joint (a slide along x, a slide along
//!   z and a hinge about y) or on a free joint; every other body on one hinge or slide
//!   (`pos`, `axis`, `range`, `limited`, `damping`, `armature`, `stiffness`, `springref`; a
//!   slide's range in metres), or on none, welded to its parent as MuJoCo welds it (its geoms
//!   join the parent's body);
//! - capsule and cylinder geoms by `fromto`, or by `pos`, `size` (radius, half-length) and
//!   `quat` or `axisangle`; sphere geoms by `pos` and radius; box geoms by `pos`, half sizes
//!   and orientation; each with `density`, `friction` (its sliding coefficient) and `margin`
//!   (its body's contact skin);
//! - `<motor>` and plain `<general>` actuators with `gear` and a `ctrlrange` of `[-1, 1]` (the
//!   environment clips actions to it).
//!
//! Elements that only draw or name things (`visual`, `asset`, `light`, `camera`, `site`,
//! `sensor`, `keyframe`, `custom`, `size`, `rgba`, `material`, `group`) are ignored, and so is a
//! `plane` geom in the world body: the ground is the environment's. Anything else that changes
//! the physics (an `armature` on the planar root, a geom's `gap`, a `contact` pair, an
//! `ellipsoid` or `mesh` geom, an `<inertial>` unless `inertiafromgeom="true"` makes MuJoCo
//! ignore it too, a ball joint) is an error that names it and its line, never a silent skip.
//! MuJoCo's soft-constraint parameters (`solref`, `solimp` and their kin) are refused the same
//! way unless the user asks for them to be ignored ([`MjcfSoftConstraints::Ignore`]).
//!
//! A `ref` on the planar root's vertical slide is the torso height the termination reads at
//! the nominal pose.
//!
//! What the file cannot say comes from the environment's own robot: Roboschool's power
//! factor, termination thresholds and contact rules (see [`robot_from_mjcf`]).

use bevy::math::Vec3;
use std::collections::HashMap;

use crate::config::{MjcfOptions, MjcfReading, MjcfSoftConstraints};
use crate::envs::locomotion::robot::{ContactRules, RobotDescription};
use crate::error::{Error, Result};
use body::{Built, Context, DEFAULT_DENSITY};
use read::{ClassDefaults, Compiler, Frame, MAIN_CLASS, Node, Options, Outcome, Reader};

mod body;
mod geom;
mod pybullet;
mod read;
#[cfg(test)]
mod reference_tests;
#[cfg(test)]
mod tests;

/// A robot from the MJCF text of `file` (named in errors), with the name, power factor,
/// termination and contact rules of `rules` (the environment's own robot): the bodies, joints
/// and actuators are the file's, in its order, and must include every body `rules`' contact
/// rules name.
pub fn robot_from_mjcf(
    text: &str,
    file: &str,
    rules: &RobotDescription,
    reading: MjcfOptions,
) -> Result<RobotDescription> {
    let fail = |reason: String| Error::Robot {
        file: file.to_string(),
        reason,
    };
    let doc = roxmltree::Document::parse(text).map_err(|e| fail(format!("not XML: {e}")))?;
    let reader = Reader { doc: &doc };
    let robot = robot(&reader, rules, reading).map_err(fail)?;
    robot.validate().map_err(fail)?;
    Ok(robot)
}

/// The robot of a parsed file.
fn robot(
    reader: &Reader,
    rules: &RobotDescription,
    reading: MjcfOptions,
) -> Outcome<RobotDescription> {
    let root = reader.doc.root_element();
    if root.tag_name().name() != "mujoco" {
        return Err(reader.at(root, "is not <mujoco>: not an MJCF file"));
    }
    let mut compiler = Compiler::default();
    let mut options = Options::default();
    let mut classes: HashMap<String, ClassDefaults> = HashMap::new();
    let mut worldbody = None;
    let mut actuators = Vec::new();
    for child in root.children().filter(Node::is_element) {
        match child.tag_name().name() {
            "compiler" => compiler = reader.compiler(child)?,
            "option" => options = reader.option(child)?,
            "default" => reader.defaults(child, &ClassDefaults::new(), &mut classes)?,
            "worldbody" => worldbody = Some(child),
            "actuator" => actuators.push(child),
            "visual" | "asset" | "sensor" | "keyframe" | "custom" | "size" | "statistic"
            | "extension" => {}
            other => {
                return Err(reader.at(
                    child,
                    format!("is not supported: a `{other}` section changes the physics"),
                ));
            }
        }
    }
    classes.entry(MAIN_CLASS.to_string()).or_default();
    let worldbody =
        worldbody.ok_or_else(|| format!("line {}: no <worldbody>", reader.line(root)))?;
    let total_mass = compiler.total_mass;
    let ctx = Context {
        reader,
        compiler,
        classes,
        // PyBullet's importer reads them and applies none.
        soft: match reading.reading {
            MjcfReading::Mujoco => reading.soft_constraints,
            MjcfReading::Pybullet => MjcfSoftConstraints::Ignore,
        },
        reading: reading.reading,
    };
    let mut out = Built::default();
    let mut root_body = None;
    for child in worldbody.children().filter(Node::is_element) {
        match child.tag_name().name() {
            "body" if root_body.is_none() => root_body = Some(child),
            "body" => {
                return Err(reader.at(
                    child,
                    "is a second body in the world: a robot is one tree of bodies",
                ));
            }
            "geom" => ctx.world_geom(child)?,
            "light" | "camera" | "site" => {}
            other => {
                return Err(reader.at(
                    child,
                    format!("`{other}` in the world body is not supported"),
                ));
            }
        }
    }
    let root_body =
        root_body.ok_or_else(|| reader.at(worldbody, "holds no body: there is no robot"))?;
    let frame = Frame {
        origin: Vec3::ZERO,
        class: MAIN_CLASS.to_string(),
    };
    let root_origin = ctx.body(root_body, &frame, None, &mut out)?;
    for section in actuators {
        for motor in section.children().filter(Node::is_element) {
            out.actuators.push(ctx.actuator(motor)?);
        }
    }
    let mut robot = RobotDescription {
        name: rules.name.clone(),
        density: DEFAULT_DENSITY,
        power: rules.power,
        root: out.bodies[0].name.clone(),
        root_joint: out.root_joint,
        root_origin: root_origin.to_array(),
        termination: rules.termination.clone(),
        contacts: ContactRules::default(),
        bodies: out.bodies,
        joints: out.joints,
        actuators: out.actuators,
        gravity: options.gravity,
        timestep: options.timestep,
        root_height: out.root_height,
    };
    match reading.reading {
        MjcfReading::Mujoco => {
            if let Some(total) = total_mass {
                set_total_mass(&mut robot, total);
            }
        }
        MjcfReading::Pybullet => as_pybullet_envs_drive_it(&mut robot, rules)?,
    }
    Ok(robot.with_contact_rules(&rules.contacts))
}

/// What `pybullet_envs` makes of the joints and motors PyBullet loaded: no joint damping,
/// armature or stiffness (its importer applies none), each actuated joint driven at the gear of
/// the environment's own robot `rules` for that joint (its `power_coef`, whatever the file's
/// gear), and the scene's gravity and timestep, not the file's. `settotalmass` is not applied.
fn as_pybullet_envs_drive_it(
    robot: &mut RobotDescription,
    rules: &RobotDescription,
) -> Outcome<()> {
    robot.density = pybullet::BULLET_DENSITY;
    for joint in &mut robot.joints {
        joint.damping = 0.0;
        joint.armature = 0.0;
        joint.stiffness = 0.0;
        joint.spring_reference = 0.0;
    }
    for actuator in &mut robot.actuators {
        let own = rules.actuators.iter().find(|a| a.joint == actuator.joint);
        actuator.gear = own.map(|a| a.gear).ok_or_else(|| {
            format!(
                "joint `{}` has a motor, and the environment's own robot drives no joint of \
                 that name, so PyBullet's environments give it no power: read the file as \
                 MuJoCo does, or name the joint as the environment's robot does",
                actuator.joint
            )
        })?;
    }
    robot.gravity = None;
    robot.timestep = None;
    Ok(())
}

/// Scales every body's density by one factor so that the robot weighs `total` kg (MuJoCo's
/// `settotalmass`, which scales masses and inertias alike).
fn set_total_mass(robot: &mut RobotDescription, total: f32) {
    let mass: f32 = (0..robot.bodies.len()).map(|b| robot.body_mass(b)).sum();
    let scale = total / mass;
    let default = robot.density;
    for body in &mut robot.bodies {
        body.density = Some(body.density.unwrap_or(default) * scale);
    }
}
