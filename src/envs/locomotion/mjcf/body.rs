//! The world body's tree: bodies and their joints, and the actuators, each element read with
//! its class's defaults (the geoms are read in `geom.rs`).

use bevy::math::Vec3;
use std::collections::HashMap;

use super::pybullet;
use super::read::{
    ClassDefaults, Compiler, Frame, MAIN_CLASS, Node, Outcome, Reader, numbers, single,
};
use crate::config::{MjcfReading, MjcfSoftConstraints};
use crate::envs::locomotion::robot::{
    ActuatorDescription, BodyDescription, JointDescription, JointKind, RootJoint,
};

/// Density of a geom that names none, kg/m^3 (MuJoCo's).
pub(super) const DEFAULT_DENSITY: f32 = 1000.0;

/// A body description with no shapes yet.
fn empty(name: &str) -> BodyDescription {
    BodyDescription {
        name: name.to_string(),
        capsules: Vec::new(),
        spheres: Vec::new(),
        cylinders: Vec::new(),
        boxes: Vec::new(),
        density: None,
        friction: 0.0,
        inertia: None,
        mass: None,
        center_of_mass: None,
        contact_skin: 0.0,
    }
}

/// What the world body's tree gives.
#[derive(Default)]
pub(super) struct Built {
    /// Bodies read so far, welded ones included (for the names of unnamed ones).
    pub(super) read: usize,
    /// The root joint.
    pub(super) root_joint: RootJoint,
    /// The `ref` of the planar root's vertical slide, where the file sets one.
    pub(super) root_height: Option<f32>,
    pub(super) bodies: Vec<BodyDescription>,
    pub(super) joints: Vec<JointDescription>,
    pub(super) actuators: Vec<ActuatorDescription>,
}

pub(super) struct Context<'r, 'a, 'input> {
    pub(super) reader: &'r Reader<'a, 'input>,
    pub(super) compiler: Compiler,
    pub(super) classes: HashMap<String, ClassDefaults>,
    pub(super) soft: MjcfSoftConstraints,
    pub(super) reading: MjcfReading,
}

/// A joint's attributes PyBullet's importer does not apply: read, and left out of the robot
/// under [`MjcfReading::Pybullet`].
const NOT_APPLIED_BY_PYBULLET: &[&str] = &["damping", "armature", "stiffness", "springref"];

/// MuJoCo's soft-constraint parameters: how its solver softens a geom's contacts and a joint's
/// limit and friction ([`MjcfSoftConstraints`]).
const SOFT_CONSTRAINTS: &[&str] = &[
    "solref",
    "solimp",
    "solmix",
    "solreflimit",
    "solimplimit",
    "solreffriction",
    "solimpfriction",
];

/// One element's attributes: its own, then its class's defaults.
pub(super) struct Attributes<'c> {
    pub(super) node: Node<'c, 'c>,
    defaults: Option<&'c HashMap<String, (String, u32)>>,
}

impl Attributes<'_> {
    pub(super) fn get(&self, name: &str) -> Option<String> {
        self.node.attribute(name).map(str::to_string).or_else(|| {
            self.defaults
                .and_then(|d| d.get(name))
                .map(|(v, _)| v.clone())
        })
    }

    /// Every attribute that applies, own and inherited, with the line it is set on.
    fn all(&self, own_line: u32) -> Vec<(String, String, u32)> {
        let mut out: Vec<(String, String, u32)> = self
            .node
            .attributes()
            .map(|a| (a.name().to_string(), a.value().to_string(), own_line))
            .collect();
        if let Some(defaults) = self.defaults {
            for (name, (value, line)) in defaults {
                if self.node.attribute(name.as_str()).is_none() {
                    out.push((name.clone(), value.clone(), *line));
                }
            }
        }
        out.sort_by(|a, b| (a.2, &a.0).cmp(&(b.2, &b.0)));
        out
    }
}

impl<'r, 'a, 'input> Context<'r, 'a, 'input> {
    pub(super) fn attributes<'c>(
        &'c self,
        node: Node<'c, 'c>,
        class: &str,
    ) -> Outcome<Attributes<'c>>
    where
        'a: 'c,
        'input: 'c,
    {
        let class = node.attribute("class").unwrap_or(class);
        let defaults = self.classes.get(class).ok_or_else(|| {
            self.reader
                .at(node, format!("names unknown class `{class}`"))
        })?;
        Ok(Attributes {
            node,
            defaults: defaults.get(node.tag_name().name()),
        })
    }

    /// Checks that every attribute `attrs` holds is one of `known` or of the drawing-only
    /// ones, and that each of `zero` is 0 where set.
    pub(super) fn check(&self, attrs: &Attributes, known: &[&str], zero: &[&str]) -> Outcome<()> {
        const DRAWING: &[&str] = &["name", "class", "rgba", "material", "group", "user"];
        let node = attrs.node;
        for (name, value, line) in attrs.all(self.reader.line(node)) {
            if DRAWING.contains(&name.as_str()) || known.contains(&name.as_str()) {
                continue;
            }
            if self.reading == MjcfReading::Pybullet
                && NOT_APPLIED_BY_PYBULLET.contains(&name.as_str())
            {
                continue;
            }
            if SOFT_CONSTRAINTS.contains(&name.as_str()) {
                if self.soft == MjcfSoftConstraints::Ignore {
                    continue;
                }
                return Err(format!(
                    "line {line}: <{}> {name}=\"{value}\" is not supported: MuJoCo's \
                     soft-constraint parameters have no counterpart in rapier; set \
                     env.mjcf_soft_constraints = \"ignore\" to load the robot with rapier's \
                     own contact and limit softness instead",
                    node.tag_name().name()
                ));
            }
            if zero.contains(&name.as_str()) {
                if numbers(&value).is_ok_and(|v| v.iter().all(|x| *x == 0.0)) {
                    continue;
                }
                return Err(format!(
                    "line {line}: <{}> {name}=\"{value}\" is not supported: rapier has no {name}; \
                     set it to 0 to load the robot without it",
                    node.tag_name().name()
                ));
            }
            return Err(format!(
                "line {line}: <{}> {name}=\"{value}\" is not supported (it changes the physics)",
                node.tag_name().name()
            ));
        }
        Ok(())
    }

    /// The element's `name`, which bodies and joints must have.
    fn name(&self, node: Node) -> Outcome<String> {
        node.attribute("name")
            .map(str::to_string)
            .ok_or_else(|| self.reader.at(node, "has no name"))
    }

    pub(super) fn vector(
        &self,
        attrs: &Attributes,
        name: &str,
        n: usize,
        default: &[f32],
    ) -> Outcome<Vec<f32>> {
        match attrs.get(name) {
            None => Ok(default.to_vec()),
            Some(text) => {
                let v = numbers(&text).map_err(|e| self.reader.at(attrs.node, e))?;
                if v.len() != n {
                    return Err(self
                        .reader
                        .at(attrs.node, format!("{name}=\"{text}\" needs {n} numbers")));
                }
                Ok(v)
            }
        }
    }

    /// The world position of `position`, given in the file inside `frame`'s body: in that
    /// body's frame, or, with `coordinate="global"`, already in the world's.
    pub(super) fn place(&self, frame: &Frame, position: Vec3) -> Vec3 {
        if self.compiler.global {
            position
        } else {
            frame.origin + position
        }
    }

    /// Reads `node` (a body in `parent`'s frame, carried by `parent_body`) and its subtree
    /// into `out`; returns the world point its joint acts at.
    pub(super) fn body(
        &self,
        node: Node,
        parent: &Frame,
        parent_body: Option<&str>,
        out: &mut Built,
    ) -> Outcome<Vec3> {
        let attrs = self.attributes(node, &parent.class)?;
        self.check(&attrs, &["pos", "childclass"], &["gravcomp"])?;
        for rotation in ["quat", "axisangle", "euler", "xyaxes", "zaxis"] {
            if node.attribute(rotation).is_some() {
                return Err(self.reader.at(
                    node,
                    format!("{rotation}: rotated bodies are not supported; rotate the geoms"),
                ));
            }
        }
        // MuJoCo names bodies optionally; an unnamed one is named after its parent and its
        // place in the file.
        let name = match (node.attribute("name"), parent_body) {
            (Some(name), _) => name.to_string(),
            (None, Some(parent)) => format!("{parent}_body{}", out.read),
            (None, None) => return Err(self.reader.at(node, "has no name")),
        };
        out.read += 1;
        let pos = self.vector(&attrs, "pos", 3, &[0.0, 0.0, 0.0])?;
        let frame = Frame {
            origin: self.place(parent, Vec3::from_slice(&pos)),
            class: node
                .attribute("childclass")
                .unwrap_or(&parent.class)
                .to_string(),
        };
        let mut joints = Vec::new();
        let mut geoms = Vec::new();
        let mut children = Vec::new();
        let mut inertial = (None, None);
        for child in node.children().filter(Node::is_element) {
            match child.tag_name().name() {
                "joint" | "freejoint" => joints.push(child),
                "geom" => geoms.push(child),
                "body" => children.push(child),
                "camera" | "site" | "light" => {}
                // PyBullet reads an <inertial>'s mass and position whatever inertiafromgeom
                // says, and not its inertia.
                "inertial" if self.reading == MjcfReading::Pybullet => {
                    inertial = self.pybullet_inertial(child, &frame)?;
                }
                // MuJoCo's own rule: with inertiafromgeom="true" every mass and inertia comes
                // from the geoms, and an <inertial> is not read.
                "inertial" if self.compiler.inertia_from_geoms_always => {}
                "inertial" => {
                    return Err(self.reader.at(
                        child,
                        "is not supported: masses and inertias come from the geoms (with \
                         inertiafromgeom=\"true\" in <compiler> MuJoCo takes them from the \
                         geoms too and ignores this element)",
                    ));
                }
                other => {
                    return Err(self
                        .reader
                        .at(child, format!("`{other}` in a body is not supported")));
                }
            }
        }
        if self.reading == MjcfReading::Pybullet && parent_body.is_some() && joints.is_empty() {
            return Err(self.reader.at(
                node,
                format!(
                    "body `{name}` has no joint: PyBullet makes it a link of its own, welded to \
                     its parent, with its own bounding-box inertia, which env.mjcf_reading = \
                     \"pybullet\" does not build; give it a joint or read the file as MuJoCo does"
                ),
            ));
        }
        if let (Some(parent_name), true) = (parent_body, joints.is_empty()) {
            // No joint: MuJoCo welds the body to its parent, so its geoms are the parent's and
            // its children hang on the parent.
            let index = (out.bodies.iter())
                .position(|b| b.name == parent_name)
                .expect("a parent is read before its children");
            let mut parent_description = std::mem::replace(&mut out.bodies[index], empty(""));
            self.add_geoms(&geoms, &frame, &mut parent_description)?;
            out.bodies[index] = parent_description;
            for child in children {
                self.body(child, &frame, Some(parent_name), out)?;
            }
            return Ok(frame.origin);
        }
        let mut acts_at = match parent_body {
            None => {
                let (root_joint, acts_at, height) = self.root_joints(&joints, &frame)?;
                out.root_joint = root_joint;
                out.root_height = height;
                acts_at
            }
            Some(parent_name) => {
                let [joint] = joints.as_slice() else {
                    return Err(self.reader.at(
                        node,
                        format!(
                            "body `{name}` has {} joints: every body but the root hangs on \
                             one hinge or slide or, with none, is welded to its parent",
                            joints.len()
                        ),
                    ));
                };
                let (joint, anchor) = self.hinge(*joint, &frame, parent_name, &name)?;
                out.joints.push(joint);
                anchor
            }
        };
        if geoms.is_empty() {
            return Err(self.reader.at(node, format!("body `{name}` has no geom")));
        }
        let mut description = empty(&name);
        let bounded = self.add_geoms(&geoms, &frame, &mut description)?;
        if self.reading == MjcfReading::Pybullet {
            let (mass, pos) = inertial;
            pybullet::set_mass_properties(&mut description, &bounded, mass, pos);
        }
        if parent_body.is_none() && out.root_joint == RootJoint::Planar && self.compiler.global {
            // The environment's rules read the torso where the planar root's hinge acts. In
            // global coordinates a file's root hinge sits where its world frame puts it
            // (pybullet_data's Hopper and Walker2D: at the world origin, 1.25 m below the
            // torso), and PyBullet reads such a torso at its centre of mass. A planar root
            // has no damping, armature, stiffness or limit here, so where its hinge sits
            // changes the coordinates the rules read, not the motion: it is put there.
            acts_at = Vec3::from_array(
                (description.center_of_mass).unwrap_or_else(|| description.centroid()),
            );
        }
        out.bodies.push(description);
        for child in children {
            self.body(child, &frame, Some(&name), out)?;
        }
        Ok(acts_at)
    }

    /// What PyBullet reads of an `<inertial>` (in `frame`'s body): its `mass` (kg) and its
    /// `pos` (world, m). Its `diaginertia` is read and not applied, as PyBullet does; any other
    /// attribute is refused.
    fn pybullet_inertial(&self, node: Node, frame: &Frame) -> Outcome<(Option<f32>, Option<Vec3>)> {
        let attrs = self.attributes(node, &frame.class)?;
        self.check(&attrs, &["mass", "pos", "diaginertia"], &[])?;
        let mass = match attrs.get("mass") {
            None => None,
            Some(text) => Some(single(&text).map_err(|e| self.reader.at(node, e))?),
        };
        if mass.is_some_and(|m| !(m.is_finite() && m > 0.0)) {
            return Err(self.reader.at(node, "mass must be more than 0"));
        }
        let pos = match attrs.get("pos") {
            None => None,
            Some(_) => {
                let pos = self.vector(&attrs, "pos", 3, &[])?;
                Some(self.place(frame, Vec3::from_slice(&pos)))
            }
        };
        Ok((mass, pos))
    }

    /// The root's joints must be MuJoCo's planar root (a slide along x, a slide along z and a
    /// hinge about y) or one free joint. Returns the root joint, the world point it acts at
    /// (the hinge's, or the body's origin for a free root) and the vertical slide's `ref`,
    /// where set.
    fn root_joints(
        &self,
        joints: &[Node],
        frame: &Frame,
    ) -> Outcome<(RootJoint, Vec3, Option<f32>)> {
        if let [joint] = joints
            && (joint.tag_name().name() == "freejoint"
                || self
                    .attributes(*joint, &frame.class)?
                    .get("type")
                    .as_deref()
                    == Some("free"))
        {
            let attrs = self.attributes(*joint, &frame.class)?;
            // A free joint has no limit, so a limit's margin does nothing.
            self.check(
                &attrs,
                &["type", "pos", "limited", "margin"],
                &["armature", "damping", "stiffness", "frictionloss"],
            )?;
            if attrs.get("limited").as_deref() == Some("true") {
                return Err(self
                    .reader
                    .at(*joint, "a limited free joint is not supported"));
            }
            return Ok((RootJoint::Free, frame.origin, None));
        }
        let mut slides = Vec::new();
        let mut hinge = None;
        let mut height = None;
        for &joint in joints {
            let attrs = self.attributes(joint, &frame.class)?;
            self.check(
                &attrs,
                &["type", "pos", "axis", "limited", "ref", "range"],
                &["armature", "damping", "stiffness", "frictionloss"],
            )?;
            if attrs.get("limited").as_deref() == Some("true") {
                return Err(self
                    .reader
                    .at(joint, "a limited root joint is not supported"));
            }
            let axis = self.vector(&attrs, "axis", 3, &[0.0, 0.0, 1.0])?;
            let axis = Vec3::from_slice(&axis).normalize_or_zero();
            let pos = self.vector(&attrs, "pos", 3, &[0.0, 0.0, 0.0])?;
            match attrs.get("type").as_deref().unwrap_or("hinge") {
                "slide" => {
                    if axis.abs_diff_eq(Vec3::Z, 1e-6)
                        && let Some(text) = attrs.get("ref")
                    {
                        height = Some(single(&text).map_err(|e| self.reader.at(joint, e))?);
                    }
                    slides.push(axis)
                }
                "hinge" => {
                    if hinge.is_some() {
                        return Err(self.reader.at(joint, "a second hinge on the root"));
                    }
                    if !axis.abs_diff_eq(Vec3::Y, 1e-6) {
                        return Err(self.reader.at(
                            joint,
                            "the root's hinge must turn about y (the robot moves in the x-z plane)",
                        ));
                    }
                    hinge = Some(self.place(frame, Vec3::from_slice(&pos)));
                }
                other => {
                    return Err(self.reader.at(
                        joint,
                        format!("a `{other}` root joint is not supported: the root is planar"),
                    ));
                }
            }
        }
        let planar = slides.len() == 2
            && slides.iter().any(|a| a.abs_diff_eq(Vec3::X, 1e-6))
            && slides.iter().any(|a| a.abs_diff_eq(Vec3::Z, 1e-6));
        match hinge {
            Some(point) if planar => Ok((RootJoint::Planar, point, height)),
            _ => Err(format!(
                "the root body's joints must be a slide along x, a slide along z and a hinge \
                 about y (MuJoCo's planar root), or one free joint; found {} slide(s) and {} \
                 hinge(s)",
                slides.len(),
                usize::from(hinge.is_some())
            )),
        }
    }

    /// The hinge or slide of body `child` on `parent`: the joint, and its world anchor.
    fn hinge(
        &self,
        node: Node,
        frame: &Frame,
        parent: &str,
        child: &str,
    ) -> Outcome<(JointDescription, Vec3)> {
        let attrs = self.attributes(node, &frame.class)?;
        self.check(
            &attrs,
            &[
                "type",
                "pos",
                "axis",
                "range",
                "limited",
                "damping",
                "armature",
                "stiffness",
                "springref",
            ],
            &["frictionloss", "ref", "margin"],
        )?;
        let kind = match attrs.get("type").as_deref().unwrap_or("hinge") {
            "hinge" => JointKind::Hinge,
            "slide" => JointKind::Slide,
            other => {
                return Err(self.reader.at(
                    node,
                    format!(
                        "a `{other}` joint is not supported below the root: only hinges and \
                         slides"
                    ),
                ));
            }
        };
        let name = self.name(node)?;
        let pos = self.vector(&attrs, "pos", 3, &[0.0, 0.0, 0.0])?;
        let axis = self.vector(&attrs, "axis", 3, &[0.0, 0.0, 1.0])?;
        let limited = attrs.get("limited").as_deref() != Some("false");
        if attrs.get("range").is_none() {
            return Err(self.reader.at(
                node,
                format!(
                    "joint `{name}` has no range: every hinge below the root needs one, which \
                     scales its observed position (with limited=\"false\" it is not enforced)"
                ),
            ));
        }
        let range = self.vector(&attrs, "range", 2, &[0.0, 0.0])?;
        // A hinge's angles in degrees, whatever the file's unit; a slide's positions stay metres.
        let to_degrees = match kind {
            JointKind::Hinge => self.compiler.angle_unit.to_degrees(),
            JointKind::Slide => 1.0,
        };
        let number = |key: &str| match attrs.get(key) {
            None => Ok(0.0),
            Some(text) => single(&text).map_err(|e| self.reader.at(node, e)),
        };
        let (damping, armature) = (number("damping")?, number("armature")?);
        let (stiffness, spring_reference) = (number("stiffness")?, number("springref")?);
        let anchor = self.place(frame, Vec3::from_slice(&pos));
        Ok((
            JointDescription {
                name,
                kind,
                parent: parent.to_string(),
                child: child.to_string(),
                anchor: anchor.to_array(),
                axis: [axis[0], axis[1], axis[2]],
                range: [range[0] * to_degrees, range[1] * to_degrees],
                limited,
                damping,
                armature,
                stiffness,
                spring_reference: spring_reference * to_degrees,
            },
            anchor,
        ))
    }

    /// A `<motor>` (or a plain `<general>`) on a joint.
    pub(super) fn actuator(&self, node: Node) -> Outcome<ActuatorDescription> {
        let kind = node.tag_name().name();
        if kind != "motor" && kind != "general" {
            return Err(self
                .reader
                .at(node, "is not supported: only motor actuators"));
        }
        let attrs = self.attributes(node, MAIN_CLASS)?;
        self.check(
            &attrs,
            &[
                "joint",
                "gear",
                "ctrlrange",
                "ctrllimited",
                "gaintype",
                "biastype",
                "dyntype",
                "gainprm",
            ],
            &["actdim", "biasprm"],
        )?;
        for (name, plain) in [
            ("gaintype", "fixed"),
            ("biastype", "none"),
            ("dyntype", "none"),
        ] {
            if let Some(value) = attrs.get(name)
                && value != plain
            {
                return Err(self.reader.at(
                    node,
                    format!("{name}=\"{value}\" is not supported: only torque motors"),
                ));
            }
        }
        if let Some(text) = attrs.get("gainprm")
            && numbers(&text)
                .map_err(|e| self.reader.at(node, e))?
                .first()
                .is_some_and(|g| *g != 1.0)
        {
            return Err(self.reader.at(
                node,
                format!("gainprm=\"{text}\" is not supported: fold it into gear"),
            ));
        }
        let joint = attrs
            .get("joint")
            .ok_or_else(|| self.reader.at(node, "names no joint"))?;
        let gear = match attrs.get("gear") {
            None => 1.0,
            Some(text) => {
                let v = numbers(&text).map_err(|e| self.reader.at(node, e))?;
                if v.iter().skip(1).any(|x| *x != 0.0) {
                    return Err(self.reader.at(
                        node,
                        format!("gear=\"{text}\" is not supported: a hinge takes one gear"),
                    ));
                }
                v[0]
            }
        };
        if attrs.get("ctrllimited").as_deref() != Some("false")
            && let Some(text) = attrs.get("ctrlrange")
            && numbers(&text).map_err(|e| self.reader.at(node, e))? != [-1.0, 1.0]
        {
            return Err(self.reader.at(
                node,
                format!(
                    "ctrlrange=\"{text}\" is not supported: the environment clips actions to \
                     [-1, 1] (scale gear instead)"
                ),
            ));
        }
        Ok(ActuatorDescription { joint, gear })
    }
}
