//! Robot descriptions: planar articulated robots as serde assets (`assets/robots/*.toml`).
//!
//! A description lists bodies (capsules with from-to points and radii, spheres, cylinders and
//! boxes, density 1000 unless stated, and optionally their own principal moments of inertia),
//! hinge and slide joints (parent, child, anchor, axis, range in degrees or metres, damping,
//! armature, stiffness),
//! actuators (a gear coefficient per joint,
//! scaled by the robot's `power`), contact rules (feet whose ground contact is observed, bodies
//! whose ground contact is a failure) and termination thresholds.
//! Coordinates are world coordinates at the nominal pose. [`RobotDescription::parse`] rejects
//! unknown keys and checks that the description forms one tree of known bodies with positive
//! radii, sensible ranges and one actuator per joint at most.
//!
//! About 510 lines of description and validation and 150 of tests; the bodies and their shapes
//! are in [`super::bodies`].

use serde::{Deserialize, Serialize};
use std::collections::{HashMap, HashSet};

use crate::envs::locomotion::bodies::is_zero;
pub use crate::envs::locomotion::bodies::{
    BodyDescription, Capsule, Cuboid, Cylinder, Sphere, distance,
};
use crate::error::{Error, Result};

/// What a joint lets its child body do against its parent.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum JointKind {
    /// Turn about the axis (angles in degrees in the file, radians in the simulation).
    #[default]
    Hinge,
    /// Slide along the axis (positions in metres).
    Slide,
}

impl JointKind {
    fn is_hinge(&self) -> bool {
        *self == JointKind::Hinge
    }
}

/// A hinge or a slide between two bodies.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointDescription {
    /// Unique name.
    pub name: String,
    /// A hinge unless stated.
    #[serde(default, skip_serializing_if = "JointKind::is_hinge")]
    pub kind: JointKind,
    /// The body closer to the root.
    pub parent: String,
    /// The body it carries.
    pub child: String,
    /// Hinge point, world coordinates at the nominal pose, m.
    pub anchor: [f32; 3],
    /// Axis (world frame): a hinge's angle is positive by the right-hand rule about it, a
    /// slide's position along it.
    pub axis: [f32; 3],
    /// Range `[lower, upper]`: degrees for a hinge, metres for a slide; the nominal pose is 0,
    /// which the range need not hold (a reset clips the joint into it).
    pub range: [f32; 2],
    /// Whether the range is enforced (MuJoCo's `limited`). Unlimited, the range only scales the
    /// joint's observed position, and a reset does not clip the joint into it.
    #[serde(default = "enforced", skip_serializing_if = "is_enforced")]
    pub limited: bool,
    /// Viscous joint damping, N·m·s/rad (N·s/m on a slide).
    pub damping: f32,
    /// Reflected rotor inertia on the joint's axis, kg·m² (MuJoCo's `armature`): added to the
    /// joint's own entry of the robot's mass matrix, so that the joint turns as if a motor's
    /// rotor spun with it. 0: none.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub armature: f32,
    /// Joint stiffness, N·m/rad (MuJoCo's `stiffness`): a spring pulling the joint towards
    /// `spring_reference`, rapier's multibody joint spring (integrated implicitly). 0: none.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub stiffness: f32,
    /// Where the spring pulls towards, degrees (metres on a slide; MuJoCo's `springref`).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub spring_reference: f32,
}

impl JointDescription {
    /// A position of this joint in the file's unit (degrees, or metres on a slide) in the
    /// simulation's (radians, or metres).
    pub fn to_simulation(&self, value: f32) -> f32 {
        match self.kind {
            JointKind::Hinge => value.to_radians(),
            JointKind::Slide => value,
        }
    }
}

fn enforced() -> bool {
    true
}

fn is_enforced(limited: &bool) -> bool {
    *limited
}

/// A torque motor on a joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorDescription {
    /// The joint it drives.
    pub joint: String,
    /// Gear coefficient: torque = power * gear * clip(a, -1, 1), N·m.
    pub gear: f32,
}

/// Ground-contact rules.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactRules {
    /// Bodies whose ground contact is a 0/1 flag at the end of the observation, in order.
    pub feet: Vec<String>,
    /// Bodies whose ground contact ends the episode as a failure.
    pub fail_on_ground: Vec<String>,
    /// Whether the feet are the robot's leaf bodies (those no joint hangs from, in the file's
    /// order) rather than `feet`'s names: the rule of a robot whose files name their feet as
    /// they like (the Ant's lower legs). [`RobotDescription::with_contact_rules`] applies it.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub leaf_feet: bool,
}

/// Failure thresholds on the torso.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Termination {
    /// The episode fails when the torso's reference point is at or below this height, m.
    pub min_torso_z: f32,
    /// The episode fails when |pitch| reaches this, rad.
    pub max_abs_pitch: f32,
}

/// How the root body moves against the world.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RootJoint {
    /// In the x-z plane: a slide along x, a slide along z and a hinge about y (MuJoCo's planar
    /// walkers, Roboschool's Hopper, Walker2D and HalfCheetah).
    #[default]
    Planar,
    /// Free in space, six degrees of freedom (MuJoCo's `freejoint`: an ant, a humanoid).
    Free,
}

impl RootJoint {
    fn is_planar(&self) -> bool {
        *self == RootJoint::Planar
    }
}

/// A whole robot: planar, or free in space.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotDescription {
    /// Robot name.
    pub name: String,
    /// Default density, kg/m^3.
    pub density: f32,
    /// Roboschool's power factor, multiplying every gear.
    pub power: f32,
    /// The body attached to the world by the root joint.
    pub root: String,
    /// The root joint: planar unless stated.
    #[serde(default, skip_serializing_if = "RootJoint::is_planar")]
    pub root_joint: RootJoint,
    /// Where the root joint acts on the root body, m (a free root: the root body's origin).
    pub root_origin: [f32; 3],
    /// Failure thresholds.
    pub termination: Termination,
    /// Contact rules.
    pub contacts: ContactRules,
    /// Bodies.
    pub bodies: Vec<BodyDescription>,
    /// Joints.
    pub joints: Vec<JointDescription>,
    /// Actuators, in action order.
    pub actuators: Vec<ActuatorDescription>,
    /// Gravity, m/s², world frame (an MJCF file's `option gravity`); absent: the
    /// environment's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gravity: Option<[f32; 3]>,
    /// The longest physics substep, s (an MJCF file's `option timestep`): the control period
    /// is split into at least as many substeps as this needs, so the integration step never
    /// exceeds it while the control period stays the environment's. Absent: the environment's
    /// substeps.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timestep: Option<f32>,
    /// The torso height the termination rule reads at the nominal pose, m, where it is not the
    /// height of the planar root's hinge: an MJCF file's `ref` on the root's vertical slide,
    /// MuJoCo's initial value of the coordinate that Gymnasium's rules read as the torso's
    /// height. Absent: the hinge's height (`root_origin`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub root_height: Option<f32>,
}

impl RobotDescription {
    /// Parses and validates a description; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<RobotDescription> {
        let robot: RobotDescription = toml::from_str(text).map_err(|e| Error::Robot {
            file: file.to_string(),
            reason: e.to_string(),
        })?;
        robot.validate().map_err(|reason| Error::Robot {
            file: file.to_string(),
            reason,
        })?;
        Ok(robot)
    }

    /// Reads and validates a description file.
    pub fn load(path: &std::path::Path) -> Result<RobotDescription> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::parse(&text, &path.display().to_string())
    }

    pub(crate) fn validate(&self) -> std::result::Result<(), String> {
        let mut names = HashSet::new();
        if !self.density.is_finite() || self.density <= 0.0 {
            return Err(format!("density must be positive, got {}", self.density));
        }
        if !self.power.is_finite() || self.power <= 0.0 {
            return Err(format!("power must be positive, got {}", self.power));
        }
        for body in &self.bodies {
            if !names.insert(body.name.as_str()) {
                return Err(format!("body `{}` is defined twice", body.name));
            }
            if body.shape_count() == 0 {
                return Err(format!(
                    "body `{}` has no shape (capsules, spheres, cylinders or boxes)",
                    body.name
                ));
            }
            let radii = (body.capsules.iter().map(|c| ("capsule", c.radius)))
                .chain(body.spheres.iter().map(|s| ("sphere", s.radius)))
                .chain(body.cylinders.iter().map(|c| ("cylinder", c.radius)));
            for (kind, radius) in radii {
                if !positive(radius) {
                    return Err(format!(
                        "body `{}` has a {kind} with non-positive radius {radius}",
                        body.name
                    ));
                }
            }
            for cylinder in &body.cylinders {
                if !positive(distance(cylinder.from, cylinder.to)) {
                    return Err(format!(
                        "body `{}` has a cylinder of zero length",
                        body.name
                    ));
                }
            }
            for cuboid in &body.boxes {
                if !cuboid.half_size.iter().all(|&h| positive(h)) {
                    return Err(format!(
                        "body `{}` has a box with half sizes {:?}: each must be positive",
                        body.name, cuboid.half_size
                    ));
                }
                let norm = cuboid.rotation.iter().map(|v| v * v).sum::<f32>().sqrt();
                if !(norm - 1.0).abs().lt(&1e-3) {
                    return Err(format!(
                        "body `{}` has a box rotation {:?} that is not a unit quaternion",
                        body.name, cuboid.rotation
                    ));
                }
            }
            if let Some(density) = body.density
                && !positive(density)
            {
                return Err(format!(
                    "body `{}` has non-positive density {density}",
                    body.name
                ));
            }
            if !non_negative(body.contact_skin) {
                return Err(format!("body `{}` has a negative contact skin", body.name));
            }
            if !non_negative(body.friction) {
                return Err(format!("body `{}` has negative friction", body.name));
            }
            if let Some(mass) = body.mass
                && !positive(mass)
            {
                return Err(format!(
                    "body `{}` has mass {mass}: it must be positive",
                    body.name
                ));
            }
            if let Some(center) = body.center_of_mass
                && !center.iter().all(|c| c.is_finite())
            {
                return Err(format!(
                    "body `{}` has a centre of mass {center:?}",
                    body.name
                ));
            }
            if let Some(inertia) = body.inertia
                && !inertia.iter().all(|&i| positive(i))
            {
                return Err(format!(
                    "body `{}` has inertia {inertia:?}: every principal moment must be positive",
                    body.name
                ));
            }
        }
        let body = |name: &str, what: &str| -> std::result::Result<(), String> {
            if names.contains(name) {
                Ok(())
            } else {
                Err(format!("{what} names unknown body `{name}`"))
            }
        };
        body(&self.root, "root")?;
        let mut joint_names = HashSet::new();
        let mut parent_of: HashMap<&str, &str> = HashMap::new();
        for joint in &self.joints {
            if !joint_names.insert(joint.name.as_str()) {
                return Err(format!("joint `{}` is defined twice", joint.name));
            }
            body(&joint.parent, &format!("joint `{}`", joint.name))?;
            body(&joint.child, &format!("joint `{}`", joint.name))?;
            if joint.child == joint.parent {
                return Err(format!(
                    "joint `{}` connects body `{}` to itself",
                    joint.name, joint.child
                ));
            }
            if joint.child == self.root {
                return Err(format!("joint `{}` has the root as its child", joint.name));
            }
            if parent_of.insert(&joint.child, &joint.parent).is_some() {
                return Err(format!("body `{}` is the child of two joints", joint.child));
            }
            let [lo, hi] = joint.range;
            if !positive(hi - lo) {
                return Err(format!(
                    "joint `{}` range [{lo}, {hi}] must satisfy lower < upper",
                    joint.name
                ));
            }
            let norm = joint.axis.iter().map(|v| v * v).sum::<f32>().sqrt();
            if !positive(norm - 1e-6) {
                return Err(format!("joint `{}` has a zero axis", joint.name));
            }
            if !non_negative(joint.damping) {
                return Err(format!("joint `{}` has negative damping", joint.name));
            }
            if !non_negative(joint.armature) {
                return Err(format!("joint `{}` has negative armature", joint.name));
            }
            if !non_negative(joint.stiffness) || !joint.spring_reference.is_finite() {
                return Err(format!(
                    "joint `{}` has stiffness {} and spring reference {}: the stiffness must be \
                     0 or more",
                    joint.name, joint.stiffness, joint.spring_reference
                ));
            }
        }
        for b in &self.bodies {
            if b.name == self.root {
                continue;
            }
            // Walk to the root; a missing parent or a loop means the bodies are not one tree.
            let mut at = b.name.as_str();
            let mut steps = 0;
            while at != self.root {
                at = parent_of.get(at).ok_or_else(|| {
                    format!("body `{at}` is not connected to the root `{}`", self.root)
                })?;
                steps += 1;
                if steps > self.bodies.len() {
                    return Err(format!("the joints form a loop through `{}`", b.name));
                }
            }
        }
        let mut driven = HashSet::new();
        for actuator in &self.actuators {
            if !joint_names.contains(actuator.joint.as_str()) {
                return Err(format!("actuator names unknown joint `{}`", actuator.joint));
            }
            if !driven.insert(actuator.joint.as_str()) {
                return Err(format!("joint `{}` has two actuators", actuator.joint));
            }
            if !positive(actuator.gear) {
                return Err(format!(
                    "actuator of `{}` has non-positive gear",
                    actuator.joint
                ));
            }
        }
        if self.actuators.is_empty() {
            return Err("the robot has no actuators".into());
        }
        for name in self
            .contacts
            .feet
            .iter()
            .chain(&self.contacts.fail_on_ground)
        {
            body(name, "contact rule")?;
        }
        if !positive(self.termination.max_abs_pitch) {
            return Err("termination.max_abs_pitch must be positive".into());
        }
        if let Some(g) = self.gravity
            && !g.iter().all(|x| x.is_finite())
        {
            return Err(format!("gravity {g:?} is not finite"));
        }
        if let Some(step) = self.timestep
            && !(positive(step) && step <= 1.0)
        {
            return Err(format!("timestep {step} must lie in (0, 1] s"));
        }
        Ok(())
    }

    /// The robot under `rules`: its contact rules become them, with the feet its own leaf
    /// bodies where `rules.leaf_feet` says so.
    pub fn with_contact_rules(mut self, rules: &ContactRules) -> Self {
        self.contacts = rules.clone();
        if rules.leaf_feet {
            let leaves = (self.bodies.iter())
                .filter(|b| b.name != self.root && !self.joints.iter().any(|j| j.parent == b.name))
                .map(|b| b.name.clone())
                .collect();
            self.contacts.feet = leaves;
        }
        self
    }

    /// The body named `name`.
    pub fn body_index(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.name == name)
    }

    /// The joint named `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Bodies ordered so that every parent comes before its children (root first).
    pub fn topological_bodies(&self) -> Vec<usize> {
        let mut order = vec![self.body_index(&self.root).expect("validated root")];
        let mut k = 0;
        while k < order.len() {
            let parent = &self.bodies[order[k]].name;
            for joint in &self.joints {
                if &joint.parent == parent {
                    order.push(self.body_index(&joint.child).expect("validated child"));
                }
            }
            k += 1;
        }
        order
    }

    /// Observation size in Roboschool's layout: 8 torso values, 2 per actuated joint, 1 per foot.
    pub fn observation_dim(&self) -> usize {
        8 + 2 * self.actuators.len() + self.contacts.feet.len()
    }

    /// Mass of a body, kg: its own `mass`, else its density times its shapes' volumes (a
    /// capsule is a cylinder and two hemispheres; overlapping shapes count twice, as in MuJoCo
    /// and rapier).
    pub fn body_mass(&self, index: usize) -> f32 {
        let body = &self.bodies[index];
        body.mass
            .unwrap_or_else(|| body.density.unwrap_or(self.density) * body.volume())
    }
}

/// `x > 0` and finite (false for NaN).
fn positive(x: f32) -> bool {
    x.is_finite() && x > 0.0
}

/// `x >= 0` and finite (false for NaN).
fn non_negative(x: f32) -> bool {
    x.is_finite() && x >= 0.0
}

/// The robot assets shipped in `assets/robots/`, by name.
pub const ROBOT_ASSETS: &[(&str, &str)] = &[
    ("hopper", include_str!("../../../assets/robots/hopper.toml")),
    (
        "walker2d",
        include_str!("../../../assets/robots/walker2d.toml"),
    ),
    (
        "halfcheetah",
        include_str!("../../../assets/robots/halfcheetah.toml"),
    ),
];

/// A shipped robot description, parsed and validated.
pub fn builtin_robot(name: &str) -> Result<RobotDescription> {
    let (_, text) = ROBOT_ASSETS
        .iter()
        .find(|(n, _)| *n == name)
        .ok_or_else(|| Error::UnknownEnv {
            name: name.to_string(),
            known: ROBOT_ASSETS
                .iter()
                .map(|(n, _)| *n)
                .collect::<Vec<_>>()
                .join(", "),
        })?;
    RobotDescription::parse(text, &format!("assets/robots/{name}.toml"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hopper_text() -> &'static str {
        ROBOT_ASSETS[0].1
    }

    #[test]
    fn shipped_robots_parse_with_roboschool_sizes() {
        for (name, obs, act) in [
            ("hopper", 15, 3),
            ("walker2d", 22, 6),
            ("halfcheetah", 26, 6),
        ] {
            let robot = builtin_robot(name).unwrap();
            assert_eq!(robot.observation_dim(), obs, "{name}");
            assert_eq!(robot.actuators.len(), act, "{name}");
            assert_eq!(robot.topological_bodies().len(), robot.bodies.len());
        }
    }

    #[test]
    fn capsule_mass_uses_density() {
        let robot = builtin_robot("hopper").unwrap();
        // Torso: r = 0.05, length 0.4: 1000 * (pi r^2 L + 4/3 pi r^3) = 3.665 kg.
        let torso = robot.body_index("torso").unwrap();
        assert!((robot.body_mass(torso) - 3.665).abs() < 1e-3);
    }

    fn expect_error(text: &str, needle: &str) {
        let err = RobotDescription::parse(text, "test.toml")
            .unwrap_err()
            .to_string();
        assert!(err.contains("test.toml") && err.contains(needle), "{err}");
    }

    #[test]
    fn a_missing_body_is_reported() {
        expect_error(
            &hopper_text().replacen("name = \"foot\"\n", "name = \"toe\"\n", 1),
            "unknown body `foot`",
        );
    }

    #[test]
    fn a_joint_naming_an_unknown_body_is_reported() {
        expect_error(
            &hopper_text().replacen("child = \"leg\"", "child = \"shin\"", 1),
            "joint `leg_joint` names unknown body `shin`",
        );
    }

    #[test]
    fn a_non_positive_radius_is_reported() {
        expect_error(
            &hopper_text().replacen("radius = 0.04", "radius = 0.0", 1),
            "non-positive radius",
        );
        expect_error(
            &hopper_text().replacen("radius = 0.04", "radius = -0.1", 1),
            "non-positive radius",
        );
    }

    /// A body's own principal moments load, and are refused unless every one is positive.
    #[test]
    fn a_bodys_own_inertia_loads_and_a_non_positive_one_is_reported() {
        let torso = "name = \"torso\"\nfriction = 0.9\n";
        assert!(hopper_text().contains(torso));
        let with = |inertia: &str| {
            hopper_text().replacen(torso, &format!("{torso}inertia = {inertia}\n"), 1)
        };
        let robot =
            RobotDescription::parse(&with("[0.11264, 0.11264, 0.01979]"), "test.toml").unwrap();
        let index = robot.body_index("torso").unwrap();
        assert_eq!(
            robot.bodies[index].inertia,
            Some([0.11264, 0.11264, 0.01979])
        );
        assert_eq!(builtin_robot("hopper").unwrap().bodies[index].inertia, None);
        expect_error(
            &with("[0.1, 0.0, 0.1]"),
            "every principal moment must be positive",
        );
        let heavy = hopper_text().replacen(torso, &format!("{torso}mass = 10.0\n"), 1);
        let robot = RobotDescription::parse(&heavy, "test.toml").unwrap();
        assert_eq!(
            robot.body_mass(index),
            10.0,
            "its own mass, not its capsules'"
        );
        expect_error(
            &hopper_text().replacen(torso, &format!("{torso}mass = -1.0\n"), 1),
            "mass -1: it must be positive",
        );
    }

    /// Leaf feet are the bodies no joint hangs from: the Hopper's foot alone; named feet are
    /// kept as given.
    #[test]
    fn leaf_feet_are_the_bodies_no_joint_hangs_from() {
        let hopper = builtin_robot("hopper").unwrap();
        let leaves = ContactRules {
            feet: vec!["thigh".into()],
            leaf_feet: true,
            ..ContactRules::default()
        };
        assert_eq!(
            hopper.clone().with_contact_rules(&leaves).contacts.feet,
            ["foot"]
        );
        let named = ContactRules {
            leaf_feet: false,
            ..leaves
        };
        assert_eq!(hopper.with_contact_rules(&named).contacts.feet, ["thigh"]);
    }

    #[test]
    fn an_unknown_key_is_reported() {
        expect_error(
            &hopper_text().replacen("damping = 1.0", "dampng = 1.0", 1),
            "dampng",
        );
        expect_error(&format!("colour = \"red\"\n{}", hopper_text()), "colour");
    }

    #[test]
    fn structural_errors_are_reported() {
        expect_error(
            &hopper_text().replacen("parent = \"leg\"", "parent = \"foot\"", 1),
            "connects body `foot` to itself",
        );
        expect_error(
            &hopper_text().replacen("range = [-45.0, 45.0]", "range = [45.0, 10.0]", 1),
            "lower < upper",
        );
        // A range may leave out the nominal pose (PyBullet's HalfCheetah front foot's does):
        // a reset then starts the joint at the range's nearer end.
        assert!(
            RobotDescription::parse(
                &hopper_text().replacen("range = [-45.0, 45.0]", "range = [10.0, 45.0]", 1),
                "test.toml"
            )
            .is_ok()
        );
        expect_error(
            &hopper_text().replacen("joint = \"foot_joint\"", "joint = \"ankle\"", 1),
            "unknown joint `ankle`",
        );
    }
}
