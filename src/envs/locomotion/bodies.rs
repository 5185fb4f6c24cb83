//! A robot's rigid bodies ([`BodyDescription`]): their shapes (capsules, spheres, cylinders and
//! boxes, world coordinates at the nominal pose), the volumes and centres those give, and the
//! mass figures a body may give in their place.

use serde::{Deserialize, Serialize};

/// A capsule, in world coordinates at the nominal pose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Capsule {
    /// One end of the segment, m.
    pub from: [f32; 3],
    /// The other end, m.
    pub to: [f32; 3],
    /// Radius, m.
    pub radius: f32,
}

/// A ball, in world coordinates at the nominal pose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sphere {
    /// Centre, m.
    pub center: [f32; 3],
    /// Radius, m.
    pub radius: f32,
}

/// A solid cylinder between two points (flat ends), in world coordinates at the nominal pose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cylinder {
    /// Centre of one end face, m.
    pub from: [f32; 3],
    /// Centre of the other, m.
    pub to: [f32; 3],
    /// Radius, m.
    pub radius: f32,
}

/// A box, in world coordinates at the nominal pose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cuboid {
    /// Centre, m.
    pub center: [f32; 3],
    /// Half extents along the box's own axes, m.
    pub half_size: [f32; 3],
    /// Orientation of the box's axes in the world, a unit quaternion `[x, y, z, w]`.
    #[serde(default = "identity_rotation")]
    pub rotation: [f32; 4],
}

fn identity_rotation() -> [f32; 4] {
    [0.0, 0.0, 0.0, 1.0]
}

/// A rigid body made of capsules, and of spheres, cylinders and boxes where a file has them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BodyDescription {
    /// Unique name.
    pub name: String,
    /// Its capsules.
    #[serde(default)]
    pub capsules: Vec<Capsule>,
    /// Its spheres.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub spheres: Vec<Sphere>,
    /// Its cylinders.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cylinders: Vec<Cylinder>,
    /// Its boxes.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub boxes: Vec<Cuboid>,
    /// Density in kg/m^3; the robot's `density` if absent.
    #[serde(default)]
    pub density: Option<f32>,
    /// Coulomb friction coefficient against the ground (combined with the ground's by maximum).
    pub friction: f32,
    /// Principal moments of inertia about the body's centre of mass, along the world's x, y
    /// and z axes at the nominal pose, kg·m², in place of those of its capsules: a simulator's
    /// or a file's own figures (PyBullet's, say, which differ from the capsule formula). The
    /// mass and the centre of mass stay the capsules'. Absent: the capsules' inertia.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inertia: Option<[f32; 3]>,
    /// Mass, kg, in place of its shapes' (their moments scale with it unless `inertia` is
    /// given): a file's `<inertial mass>`, or a simulator's figure.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass: Option<f32>,
    /// Centre of mass, world coordinates at the nominal pose, m, in place of its shapes'.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub center_of_mass: Option<[f32; 3]>,
    /// Contact skin, m (MuJoCo's geom `margin`): contacts hold the body this far off what it
    /// touches, as if its shapes were that much larger for contacts alone. 0: none.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub contact_skin: f32,
}

impl BodyDescription {
    /// The body's own mass figures, for a body whose frame's origin is `origin` (world
    /// coordinates at the nominal pose).
    pub fn mass_overrides(&self, origin: bevy::math::Vec3) -> crate::env::view::MassOverrides {
        crate::env::view::MassOverrides {
            mass: self.mass,
            center: (self.center_of_mass).map(|c| bevy::math::Vec3::from_array(c) - origin),
            inertia: self.inertia.map(bevy::math::Vec3::from_array),
        }
    }
}

impl BodyDescription {
    /// How many shapes the body has, of every kind.
    pub fn shape_count(&self) -> usize {
        self.capsules.len() + self.spheres.len() + self.cylinders.len() + self.boxes.len()
    }

    /// The sum of its shapes' volumes, m³.
    pub fn volume(&self) -> f32 {
        self.shape_volumes().map(|(_, v)| v).sum()
    }

    /// The centre of its shapes, weighted by their volumes: its centre of mass at one density,
    /// world coordinates at the nominal pose, m.
    pub fn centroid(&self) -> [f32; 3] {
        let mut sum = [0.0; 3];
        for (centre, v) in self.shape_volumes() {
            for (s, c) in sum.iter_mut().zip(centre) {
                *s += c * v;
            }
        }
        sum.map(|s| s / self.volume())
    }

    /// Each shape's centre (m) and volume (m³).
    fn shape_volumes(&self) -> impl Iterator<Item = ([f32; 3], f32)> + '_ {
        use std::f32::consts::PI;
        let ball = |r: f32| 4.0 / 3.0 * PI * r.powi(3);
        let mid = |a: [f32; 3], b: [f32; 3]| [0, 1, 2].map(|k| (a[k] + b[k]) / 2.0);
        let capsules = self.capsules.iter().map(move |c| {
            let v = PI * c.radius * c.radius * distance(c.from, c.to) + ball(c.radius);
            (mid(c.from, c.to), v)
        });
        let spheres = self.spheres.iter().map(move |s| (s.center, ball(s.radius)));
        let cylinders = (self.cylinders.iter()).map(move |c| {
            let v = PI * c.radius * c.radius * distance(c.from, c.to);
            (mid(c.from, c.to), v)
        });
        let boxes =
            (self.boxes.iter()).map(|b| (b.center, 8.0 * b.half_size.iter().product::<f32>()));
        capsules.chain(spheres).chain(cylinders).chain(boxes)
    }
}

/// Euclidean distance.
pub fn distance(a: [f32; 3], b: [f32; 3]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Whether a value is 0 (serde leaves such keys out of a written file).
pub(crate) fn is_zero(value: &f32) -> bool {
    *value == 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A capsule along z from 0 to 1 (r = 0.1) and a ball at x = 1 (r = 0.1): the capsule's
    /// volume is pi r^2 + 4/3 pi r^3 = 0.035605, the ball's 4/3 pi r^3 = 0.0041888, so the
    /// centroid is (0.0041888, 0, 0.5 * 0.035605) / 0.039794 = (0.10526, 0, 0.44737).
    #[test]
    fn a_centroid_by_hand() {
        let body = BodyDescription {
            capsules: vec![Capsule {
                from: [0.0, 0.0, 0.0],
                to: [0.0, 0.0, 1.0],
                radius: 0.1,
            }],
            spheres: vec![Sphere {
                center: [1.0, 0.0, 0.0],
                radius: 0.1,
            }],
            name: "by hand".into(),
            cylinders: Vec::new(),
            boxes: Vec::new(),
            density: None,
            friction: 1.0,
            inertia: None,
            mass: None,
            center_of_mass: None,
            contact_skin: 0.0,
        };
        let [x, y, z] = body.centroid();
        assert!((x - 0.10526).abs() < 1e-4 && y == 0.0 && (z - 0.44737).abs() < 1e-4);
    }
}
