//! Geoms: the shapes of a body, with the density, friction and margin they give it, and the
//! ground plane of the world body.

use bevy::math::{Quat, Vec3};

use super::body::{Attributes, Context, DEFAULT_DENSITY};
use super::pybullet::BulletGeom;
use super::read::{Frame, MAIN_CLASS, Node, Outcome, numbers, single};
use crate::envs::locomotion::robot::{BodyDescription, Capsule, Cuboid, Cylinder, Sphere};

/// One geom, in world coordinates at the nominal pose.
enum Geom {
    Capsule(Capsule),
    Sphere(Sphere),
    Cylinder(Cylinder),
    Box(Cuboid),
}

impl Context<'_, '_, '_> {
    /// A plane in the world body is the ground, which is the environment's.
    pub(super) fn world_geom(&self, node: Node) -> Outcome<()> {
        let attrs = self.attributes(node, MAIN_CLASS)?;
        if attrs.get("type").as_deref() != Some("plane") {
            return Err(self.reader.at(
                node,
                "a geom fixed to the world is not supported: the scenery is the environment's",
            ));
        }
        let pos = self.vector(&attrs, "pos", 3, &[0.0, 0.0, 0.0])?;
        if pos[2] != 0.0 {
            return Err(self.reader.at(
                node,
                "a ground plane away from z = 0 is not supported: the environment's ground is at 0",
            ));
        }
        Ok(())
    }

    /// Adds `geoms` (in `frame`) to `body`: one density and one friction per body, those of
    /// the geoms it has already where it has any. Returns them as Bullet bounds them, in order.
    pub(super) fn add_geoms(
        &self,
        geoms: &[Node],
        frame: &Frame,
        body: &mut BodyDescription,
    ) -> Outcome<Vec<BulletGeom>> {
        let mut bullet = Vec::with_capacity(geoms.len());
        let had_geoms = body.shape_count() > 0;
        let (mut density, mut friction, mut margin) = if had_geoms {
            (
                Some(body.density.unwrap_or(DEFAULT_DENSITY)),
                Some(body.friction),
                Some(body.contact_skin),
            )
        } else {
            (None, None, None)
        };
        for &geom in geoms {
            let (shape, [d, f, m], bounded) = self.geom(geom, frame)?;
            bullet.push(bounded);
            match shape {
                Geom::Capsule(c) => body.capsules.push(c),
                Geom::Sphere(s) => body.spheres.push(s),
                Geom::Cylinder(c) => body.cylinders.push(c),
                Geom::Box(b) => body.boxes.push(b),
            }
            let each = [
                (&mut density, d, "density"),
                (&mut friction, f, "friction"),
                (&mut margin, m, "margin"),
            ];
            for (seen, now, what) in each {
                match *seen {
                    None => *seen = Some(now),
                    Some(before) if before == now => {}
                    Some(before) => {
                        return Err(self.reader.at(
                            geom,
                            format!(
                                "{what} {now} differs from {before} of another geom of body \
                                 `{}`: one {what} per body",
                                body.name
                            ),
                        ));
                    }
                }
            }
        }
        if let (Some(density), Some(friction), Some(margin)) = (density, friction, margin) {
            body.density = (density != DEFAULT_DENSITY).then_some(density);
            body.friction = friction;
            body.contact_skin = margin;
        }
        Ok(bullet)
    }

    /// A geom in world coordinates, with its density and sliding friction: a capsule or a
    /// cylinder by `fromto` or by `pos`, `size` (radius, half-length) and orientation; a
    /// sphere by `pos` and `size` (radius); a box by `pos`, `size` (half sizes) and orientation.
    /// Also the geom as Bullet bounds it.
    fn geom(&self, node: Node, frame: &Frame) -> Outcome<(Geom, [f32; 3], BulletGeom)> {
        let attrs = self.attributes(node, &frame.class)?;
        self.check(
            &attrs,
            &[
                "type",
                "size",
                "fromto",
                "pos",
                "quat",
                "axisangle",
                "density",
                "friction",
                "condim",
                "contype",
                "conaffinity",
                "margin",
            ],
            &["gap"],
        )?;
        let kind = attrs.get("type").unwrap_or_else(|| "sphere".into());
        if !["capsule", "cylinder", "sphere", "box"].contains(&kind.as_str()) {
            return Err(self.reader.at(
                node,
                format!(
                    "a `{kind}` geom is not supported: the robot builder takes capsules, \
                     cylinders, spheres and boxes"
                ),
            ));
        }
        if attrs.get("fromto").is_some() && (kind == "sphere" || kind == "box") {
            return Err(self.reader.at(
                node,
                format!("fromto on a `{kind}` geom is not supported: give pos and size"),
            ));
        }
        if let Some(condim) = attrs.get("condim")
            && condim != "1"
            && condim != "3"
        {
            return Err(self.reader.at(
                node,
                format!(
                    "condim=\"{condim}\" is not supported: contacts have sliding friction only"
                ),
            ));
        }
        let size = match attrs.get("size") {
            Some(text) => numbers(&text).map_err(|e| self.reader.at(node, e))?,
            None => return Err(self.reader.at(node, "has no size")),
        };
        let needed = match kind.as_str() {
            "box" => 3,
            _ => 1,
        };
        if size.len() < needed {
            return Err(self.reader.at(
                node,
                format!(
                    "a `{kind}` geom needs {needed} size number(s), got {}",
                    size.len()
                ),
            ));
        }
        let center = || -> Outcome<Vec3> {
            let pos = self.vector(&attrs, "pos", 3, &[0.0, 0.0, 0.0])?;
            Ok(self.place(frame, Vec3::from_slice(&pos)))
        };
        let radius = size[0];
        let by_fromto = attrs.get("fromto").is_some();
        let rotation = self.rotation(&attrs)?;
        let (from, to) = if kind == "sphere" || kind == "box" {
            (Vec3::ZERO, Vec3::ZERO)
        } else if let Some(text) = attrs.get("fromto") {
            let v = numbers(&text).map_err(|e| self.reader.at(node, e))?;
            if v.len() != 6 {
                return Err(self
                    .reader
                    .at(node, format!("fromto=\"{text}\" needs 6 numbers")));
            }
            (
                self.place(frame, Vec3::new(v[0], v[1], v[2])),
                self.place(frame, Vec3::new(v[3], v[4], v[5])),
            )
        } else {
            let Some(&half) = size.get(1) else {
                return Err(self.reader.at(
                    node,
                    format!("a {kind} without fromto needs size=\"radius half-length\""),
                ));
            };
            let pos = center()?;
            let axis = rotation * Vec3::Z * half;
            (pos - axis, pos + axis)
        };
        let density = match attrs.get("density") {
            None => DEFAULT_DENSITY,
            Some(text) => single(&text).map_err(|e| self.reader.at(node, e))?,
        };
        let friction = match attrs.get("friction") {
            None => 1.0,
            Some(text) => *numbers(&text)
                .map_err(|e| self.reader.at(node, e))?
                .first()
                .ok_or_else(|| self.reader.at(node, "friction is empty"))?,
        };
        let segment = |capsule| {
            BulletGeom::segment(capsule, from, to, radius, by_fromto, rotation, frame.origin)
        };
        let (geom, bounded) = match kind.as_str() {
            "capsule" => (
                Geom::Capsule(Capsule {
                    from: from.to_array(),
                    to: to.to_array(),
                    radius,
                }),
                segment(true),
            ),
            "cylinder" => (
                Geom::Cylinder(Cylinder {
                    from: from.to_array(),
                    to: to.to_array(),
                    radius,
                }),
                segment(false),
            ),
            "sphere" => {
                let centre = center()?;
                (
                    Geom::Sphere(Sphere {
                        center: centre.to_array(),
                        radius,
                    }),
                    BulletGeom::sphere(centre, radius, frame.origin),
                )
            }
            _ => {
                let (centre, half) = (center()?, Vec3::new(size[0], size[1], size[2]));
                (
                    Geom::Box(Cuboid {
                        center: centre.to_array(),
                        half_size: half.to_array(),
                        rotation: rotation.to_array(),
                    }),
                    BulletGeom::cuboid(centre, half, rotation, frame.origin),
                )
            }
        };
        let margin = match attrs.get("margin") {
            None => 0.0,
            Some(text) => single(&text).map_err(|e| self.reader.at(node, e))?,
        };
        if !(margin.is_finite() && margin >= 0.0) {
            return Err(self
                .reader
                .at(node, format!("margin {margin} must be 0 or more")));
        }
        Ok((geom, [density, friction, margin], bounded))
    }

    /// A geom's orientation from `quat` (w, x, y, z) or `axisangle` (x, y, z, angle).
    fn rotation(&self, attrs: &Attributes) -> Outcome<Quat> {
        match (attrs.get("quat"), attrs.get("axisangle")) {
            (Some(_), Some(_)) => Err(self.reader.at(attrs.node, "has both quat and axisangle")),
            (Some(_), None) => {
                let q = self.vector(attrs, "quat", 4, &[])?;
                Ok(Quat::from_xyzw(q[1], q[2], q[3], q[0]).normalize())
            }
            (None, Some(_)) => {
                let v = self.vector(attrs, "axisangle", 4, &[])?;
                let axis = Vec3::new(v[0], v[1], v[2]).normalize_or_zero();
                if axis == Vec3::ZERO {
                    return Err(self.reader.at(attrs.node, "axisangle has a zero axis"));
                }
                Ok(Quat::from_axis_angle(axis, v[3] * self.compiler.angle_unit))
            }
            (None, None) => Ok(Quat::IDENTITY),
        }
    }
}
