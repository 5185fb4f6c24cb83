//! A body description's shapes as rapier colliders and as what Rerun draws, both in the body's
//! frame: the world coordinates of the nominal pose less the body's origin (bodies are not
//! rotated at the nominal pose).

use bevy::prelude::*;
use bevy_rapier3d::prelude::Collider;

use crate::env::BodyShape;
use crate::envs::locomotion::robot::BodyDescription;

/// The rotation that takes `from` onto the direction `to - from`; identity for a zero segment.
fn along(axis: Vec3, from: Vec3, to: Vec3) -> Quat {
    Quat::from_rotation_arc(axis, (to - from).normalize_or(axis))
}

/// Every shape of `body` as `(position, rotation, collider)` in the frame of a body whose
/// origin is `origin`, in the order capsules, spheres, cylinders, boxes. Rapier's cylinders run
/// along their own y axis.
pub fn body_shapes(body: &BodyDescription, origin: Vec3) -> Vec<(Vec3, Quat, Collider)> {
    let local = |p: [f32; 3]| Vec3::from_array(p) - origin;
    let capsules = body.capsules.iter().map(|c| {
        let shape = Collider::capsule(local(c.from), local(c.to), c.radius);
        (Vec3::ZERO, Quat::IDENTITY, shape)
    });
    let spheres =
        (body.spheres.iter()).map(|s| (local(s.center), Quat::IDENTITY, Collider::ball(s.radius)));
    let cylinders = body.cylinders.iter().map(|c| {
        let (from, to) = (local(c.from), local(c.to));
        let shape = Collider::cylinder(from.distance(to) / 2.0, c.radius);
        ((from + to) / 2.0, along(Vec3::Y, from, to), shape)
    });
    let boxes = body.boxes.iter().map(|b| {
        let [hx, hy, hz] = b.half_size;
        let rotation = Quat::from_array(b.rotation).normalize();
        (local(b.center), rotation, Collider::cuboid(hx, hy, hz))
    });
    capsules
        .chain(spheres)
        .chain(cylinders)
        .chain(boxes)
        .collect()
}

/// The collider of `body`: its one shape where it has one (placed in the body's frame, as
/// [`body_shapes`]), else a compound of all of them.
pub fn body_collider(body: &BodyDescription, origin: Vec3) -> Collider {
    let mut shapes = body_shapes(body, origin);
    match shapes.as_slice() {
        [(position, rotation, _)] if *position == Vec3::ZERO && *rotation == Quat::IDENTITY => {
            shapes.pop().expect("one shape").2
        }
        _ => Collider::compound(shapes),
    }
}

/// What Rerun draws of `body`, in the frame of a body whose origin is `origin`.
pub fn body_visual(body: &BodyDescription, origin: Vec3) -> Vec<BodyShape> {
    let local = |p: [f32; 3]| Vec3::from_array(p) - origin;
    let capsules = body.capsules.iter().map(|c| BodyShape::Capsule {
        from: local(c.from),
        to: local(c.to),
        radius: c.radius,
    });
    let spheres = body.spheres.iter().map(|s| BodyShape::Sphere {
        center: local(s.center),
        radius: s.radius,
    });
    let cylinders = body.cylinders.iter().map(|c| BodyShape::Cylinder {
        from: local(c.from),
        to: local(c.to),
        radius: c.radius,
    });
    let boxes = body.boxes.iter().map(|b| BodyShape::Cuboid {
        center: local(b.center),
        half_size: Vec3::from_array(b.half_size),
        rotation: Quat::from_array(b.rotation).normalize(),
    });
    capsules
        .chain(spheres)
        .chain(cylinders)
        .chain(boxes)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body() -> BodyDescription {
        toml::from_str(
            r#"
            name = "b"
            friction = 1.0
            capsules = [{ from = [0.0, 0.0, 1.0], to = [0.4, 0.0, 1.0], radius = 0.05 }]
            spheres = [{ center = [0.0, 0.0, 1.25], radius = 0.25 }]
            cylinders = [{ from = [0.0, 0.0, 1.0], to = [0.0, 0.0, 0.6], radius = 0.1 }]
            boxes = [{ center = [1.0, 0.0, 1.0], half_size = [0.1, 0.2, 0.3] }]
            "#,
        )
        .unwrap()
    }

    /// By hand, at density 1000: capsule 1000 (pi 0.05^2 0.4 + 4/3 pi 0.05^3) = 3.6652 kg,
    /// sphere 1000 * 4/3 pi 0.25^3 = 65.4498 kg, cylinder 1000 pi 0.1^2 0.4 = 12.5664 kg, box
    /// 1000 * 0.2 * 0.4 * 0.6 = 48 kg; rapier's compound weighs the same, and the cylinder sits
    /// at its midpoint, turned from y onto -z.
    #[test]
    fn shapes_weigh_their_volumes_and_sit_where_described() {
        let body = body();
        let by_hand = 3.6652 + 65.4498 + 12.5664 + 48.0;
        assert!(
            (1000.0 * body.volume() - by_hand).abs() < 1e-3,
            "{}",
            body.volume()
        );
        let origin = Vec3::new(0.0, 0.0, 1.0);
        let collider = body_collider(&body, origin);
        let mass = collider.raw.mass_properties(1000.0).mass();
        assert!((mass - by_hand).abs() < 1e-2, "{mass}");
        let shapes = body_shapes(&body, origin);
        let (position, rotation, _) = &shapes[2];
        assert!((*position - Vec3::new(0.0, 0.0, -0.2)).length() < 1e-6);
        assert!((*rotation * Vec3::Y - Vec3::NEG_Z).length() < 1e-6);
        assert_eq!(shapes[1].0, Vec3::new(0.0, 0.0, 0.25));
        assert_eq!(body_visual(&body, origin).len(), 4);
    }
}
