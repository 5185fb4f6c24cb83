//! The reading of an MJCF file that every element shares: positions in the text for errors,
//! the compiler and option settings, default classes, and numbers.

use bevy::math::Vec3;
use std::collections::HashMap;

/// Attribute values by element kind (`joint`, `geom`, `motor`, ...) of one default class,
/// inherited ones included, each with the line it was set on.
pub(super) type ClassDefaults = HashMap<String, HashMap<String, (String, u32)>>;

/// The name of MuJoCo's top-level default class.
pub(super) const MAIN_CLASS: &str = "main";

pub(super) type Node<'a, 'input> = roxmltree::Node<'a, 'input>;
pub(super) type Outcome<T> = std::result::Result<T, String>;

/// A body's frame: its world position (bodies are unrotated) and its default class.
#[derive(Clone)]
pub(super) struct Frame {
    pub(super) origin: Vec3,
    pub(super) class: String,
}

pub(super) struct Reader<'a, 'input> {
    pub(super) doc: &'a roxmltree::Document<'input>,
}

/// What the compiler settings change in reading the rest.
pub(super) struct Compiler {
    /// Radians per unit of the file's angles.
    pub(super) angle_unit: f32,
    /// The robot's total mass, kg (`settotalmass`): every density is scaled to give it.
    pub(super) total_mass: Option<f32>,
    /// `coordinate="global"`: positions in the file are world positions, a body's included,
    /// instead of positions in the enclosing body's frame.
    pub(super) global: bool,
    /// `inertiafromgeom="true"`: MuJoCo takes every body's mass and inertia from its geoms and
    /// ignores `<inertial>` elements. Otherwise (`auto`, MuJoCo's default) an `<inertial>`
    /// would set them.
    pub(super) inertia_from_geoms_always: bool,
}

impl Default for Compiler {
    fn default() -> Self {
        Compiler {
            angle_unit: std::f32::consts::PI / 180.0,
            total_mass: None,
            global: false,
            inertia_from_geoms_always: false,
        }
    }
}

/// What `<option>` sets.
#[derive(Default)]
pub(super) struct Options {
    /// Gravity, m/s², where it is not MuJoCo's default.
    pub(super) gravity: Option<[f32; 3]>,
    /// The physics step, s.
    pub(super) timestep: Option<f32>,
}

impl<'a, 'input> Reader<'a, 'input> {
    pub(super) fn line(&self, node: Node) -> u32 {
        self.doc.text_pos_at(node.range().start).row
    }

    pub(super) fn at(&self, node: Node, what: impl std::fmt::Display) -> String {
        format!(
            "line {}: <{}> {what}",
            self.line(node),
            node.tag_name().name()
        )
    }

    pub(super) fn compiler(&self, node: Node) -> Outcome<Compiler> {
        let mut compiler = Compiler::default();
        for attr in node.attributes() {
            let value = attr.value();
            match attr.name() {
                "angle" => {
                    compiler.angle_unit = match value {
                        "degree" => std::f32::consts::PI / 180.0,
                        "radian" => 1.0,
                        _ => {
                            return Err(
                                self.at(node, format!("angle=\"{value}\": degree or radian"))
                            );
                        }
                    }
                }
                "inertiafromgeom" if value == "true" || value == "auto" => {
                    compiler.inertia_from_geoms_always = value == "true";
                }
                "settotalmass" => {
                    let mass = single(value).map_err(|e| self.at(node, e))?;
                    // MuJoCo ignores a non-positive total mass.
                    compiler.total_mass = (mass > 0.0).then_some(mass);
                }
                "coordinate" if value == "local" || value == "global" => {
                    compiler.global = value == "global";
                }
                "autolimits" | "meshdir" | "texturedir" | "assetdir" => {}
                name => {
                    return Err(self.at(
                        node,
                        format!("{name}=\"{value}\" is not supported (masses and inertias come from the geoms)"),
                    ));
                }
            }
        }
        Ok(compiler)
    }

    /// Reads `<option>`: `gravity` (MuJoCo's default, 9.81 down, is read as the environment's
    /// 9.8, the value Roboschool's rules were written for; any other value is the robot's) and
    /// `timestep` (the longest physics substep, the control period staying the environment's).
    pub(super) fn option(&self, node: Node) -> Outcome<Options> {
        let mut options = Options::default();
        for attr in node.attributes() {
            let value = attr.value();
            match attr.name() {
                "gravity" => {
                    let g = numbers(value).map_err(|e| self.at(node, e))?;
                    let [x, y, z] = g[..] else {
                        return Err(self.at(node, format!("gravity=\"{value}\" needs 3 numbers")));
                    };
                    let mujoco_default = [0.0, 0.0, -9.81];
                    if g.iter()
                        .zip(mujoco_default)
                        .any(|(a, b)| (a - b).abs() > 0.011)
                    {
                        options.gravity = Some([x, y, z]);
                    }
                }
                "timestep" => {
                    let step = single(value).map_err(|e| self.at(node, e))?;
                    if !(step.is_finite() && step > 0.0 && step <= 1.0) {
                        return Err(
                            self.at(node, format!("timestep=\"{value}\" must lie in (0, 1] s"))
                        );
                    }
                    options.timestep = Some(step);
                }
                // Rapier integrates every robot with its own semi-implicit Euler scheme: the
                // integrator changes how closely a step follows the model, not the model.
                "integrator" if ["Euler", "RK4", "implicit", "implicitfast"].contains(&value) => {}
                name => {
                    return Err(self.at(
                        node,
                        format!(
                            "{name}=\"{value}\" is not supported: it changes the physics, and \
                             rapier has no such setting; remove it to run the robot without it"
                        ),
                    ));
                }
            }
        }
        if let Some(child) = node.children().find(Node::is_element) {
            return Err(self.at(child, "inside <option> is not supported"));
        }
        Ok(options)
    }

    /// Reads a `<default>` element (class `main` unless named) over its parent's `inherited`
    /// values, and its nested classes.
    pub(super) fn defaults(
        &self,
        node: Node,
        inherited: &ClassDefaults,
        classes: &mut HashMap<String, ClassDefaults>,
    ) -> Outcome<()> {
        let name = node.attribute("class").unwrap_or(MAIN_CLASS).to_string();
        let mut own = inherited.clone();
        let nested: Vec<Node> = node
            .children()
            .filter(Node::is_element)
            .filter(|c| c.tag_name().name() == "default")
            .collect();
        for element in node.children().filter(Node::is_element) {
            let kind = element.tag_name().name();
            if kind == "default" {
                continue;
            }
            let line = self.line(element);
            let values = own.entry(kind.to_string()).or_default();
            for attr in element.attributes() {
                values.insert(attr.name().to_string(), (attr.value().to_string(), line));
            }
        }
        if classes.insert(name.clone(), own.clone()).is_some() {
            return Err(self.at(node, format!("class `{name}` is defined twice")));
        }
        for child in nested {
            self.defaults(child, &own, classes)?;
        }
        Ok(())
    }
}

/// The numbers of a space-separated attribute.
pub(super) fn numbers(text: &str) -> Outcome<Vec<f32>> {
    text.split_whitespace()
        .map(|t| {
            t.parse::<f32>()
                .map_err(|_| format!("`{t}` in \"{text}\" is not a number"))
        })
        .collect()
}

/// The one number of an attribute.
pub(super) fn single(text: &str) -> Outcome<f32> {
    match numbers(text)?.as_slice() {
        [x] => Ok(*x),
        _ => Err(format!("\"{text}\" is not one number")),
    }
}
