//! What PyBullet's `loadMJCF` makes of a file's masses, centres of mass and inertias, for
//! [`MjcfReading::Pybullet`](crate::config::MjcfReading::Pybullet).
//!
//! Bullet gives each link the compound of its geoms' shapes, and a compound's inertia is not
//! the sum of its shapes': it is that of the solid box bounding the compound, with the link's
//! mass (Bullet's `btCompoundShape::calculateLocalInertia`), `I_x = m (l_y² + l_z²) / 12` and
//! likewise about y and z, for the bound's sides `l` along the link's axes. Each geom's part
//! of the bound:
//! - a capsule by `fromto` is two spheres (a multi-sphere shape) inside Bullet's collision
//!   margin, [`BULLET_MARGIN`]: the capsule's own bound, that much larger on every side;
//! - a capsule by `pos` and `size` is a capsule shape, bounded by its box (radius, radius,
//!   radius + half-length) turned by its orientation;
//! - a cylinder is bounded by its box (radius, radius, half-length), turned by its
//!   orientation, or by `fromto` the shortest way from z onto its axis;
//! - a box by itself, turned; a sphere by its cube.
//!
//! A link of one sphere, or of one cylinder along z, centred on its inertial frame, is that
//! shape alone, with its own inertia: 2/5 m r² for the sphere, m (3 r² + l²) / 12 across the
//! cylinder and m r² / 2 along it.
//!
//! The inertial frame (the link's centre of mass) is where the importer leaves it after the
//! link's last geom: at its midpoint for a geom by `fromto`, at the body's origin for any
//! other. An `<inertial pos>` puts it there instead. Each rule was measured against PyBullet
//! 3.2.7's `getDynamicsInfo` on small files (the tests) and on pybullet_data's Hopper,
//! Walker2D and HalfCheetah.

use bevy::math::{Mat3, Quat, Vec3};

use crate::envs::locomotion::robot::BodyDescription;

/// Bullet's collision margin around a convex shape that does not hold it inside (a
/// multi-sphere shape), m.
pub(super) const BULLET_MARGIN: f32 = 0.04;

/// Density PyBullet gives every geom, kg/m³ (it does not read a geom's `density`).
pub(super) const BULLET_DENSITY: f32 = 1000.0;

/// One geom as Bullet bounds it, in world coordinates at the nominal pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct BulletGeom {
    /// The low corner of its bound, m.
    pub(super) low: Vec3,
    /// The high corner of its bound, m.
    pub(super) high: Vec3,
    /// Where the importer leaves the link's inertial frame after this geom, m.
    pub(super) inertial_origin: Vec3,
    /// Its own inertia per unit mass (kg·m² per kg, along x, y, z) and centre, for a shape
    /// Bullet takes alone when it is a link's only geom and sits on its inertial frame.
    pub(super) alone: Option<(Vec3, Vec3)>,
}

impl BulletGeom {
    /// A capsule or a cylinder from `from` to `to` (radius `radius`), as Bullet bounds it:
    /// `by_fromto` says whether the file gave it by `fromto` (otherwise by `pos`, `size` and
    /// `rotation`); `body_origin` is its body's.
    pub(super) fn segment(
        capsule: bool,
        from: Vec3,
        to: Vec3,
        radius: f32,
        by_fromto: bool,
        rotation: Quat,
        body_origin: Vec3,
    ) -> Self {
        let centre = (from + to) / 2.0;
        let half_length = from.distance(to) / 2.0;
        let inertial_origin = if by_fromto { centre } else { body_origin };
        if capsule && by_fromto {
            let reach = Vec3::splat(radius + BULLET_MARGIN);
            return Self {
                low: from.min(to) - reach,
                high: from.max(to) + reach,
                inertial_origin,
                alone: None,
            };
        }
        let rotation = if by_fromto {
            Quat::from_rotation_arc(Vec3::Z, (to - from).normalize_or(Vec3::Z))
        } else {
            rotation
        };
        let along = if capsule {
            radius + half_length
        } else {
            half_length
        };
        let half = turned_half_extents(rotation, Vec3::new(radius, radius, along));
        let alone = (!capsule && rotation.abs_diff_eq(Quat::IDENTITY, 1e-6)).then(|| {
            let across = (3.0 * radius * radius + 4.0 * half_length * half_length) / 12.0;
            (Vec3::new(across, across, radius * radius / 2.0), centre)
        });
        Self {
            low: centre - half,
            high: centre + half,
            inertial_origin,
            alone,
        }
    }

    /// A sphere.
    pub(super) fn sphere(centre: Vec3, radius: f32, body_origin: Vec3) -> Self {
        Self {
            low: centre - Vec3::splat(radius),
            high: centre + Vec3::splat(radius),
            inertial_origin: body_origin,
            alone: Some((Vec3::splat(0.4 * radius * radius), centre)),
        }
    }

    /// A box of half extents `half` turned by `rotation`.
    pub(super) fn cuboid(centre: Vec3, half: Vec3, rotation: Quat, body_origin: Vec3) -> Self {
        let half = turned_half_extents(rotation, half);
        Self {
            low: centre - half,
            high: centre + half,
            inertial_origin: body_origin,
            alone: None,
        }
    }
}

/// The half extents of the bound of a box of half extents `half` turned by `rotation`:
/// `|R| half`, as Bullet's `btTransformAabb` computes it.
fn turned_half_extents(rotation: Quat, half: Vec3) -> Vec3 {
    let r = Mat3::from_quat(rotation);
    let abs = Mat3::from_cols(r.x_axis.abs(), r.y_axis.abs(), r.z_axis.abs());
    abs * half
}

/// The principal moments (kg·m², along x, y, z) of a solid box of sides `sides` (m) and mass
/// `mass` (kg): `m (l_y² + l_z²) / 12` about x, and likewise.
pub(super) fn box_inertia(mass: f32, sides: Vec3) -> Vec3 {
    let s = sides * sides;
    Vec3::new(s.y + s.z, s.x + s.z, s.x + s.y) * mass / 12.0
}

/// The centre of mass (world, m) and principal moments (kg·m²) PyBullet gives a link of
/// mass `mass` whose geoms are `geoms` (in the file's order), with an `<inertial pos>`
/// (world, m) where the file has one.
pub(super) fn mass_properties(
    geoms: &[BulletGeom],
    mass: f32,
    inertial_pos: Option<Vec3>,
) -> (Vec3, Vec3) {
    let last = geoms.last().expect("a body has a geom");
    let centre = inertial_pos.unwrap_or(last.inertial_origin);
    if let [only] = geoms
        && let Some((per_kg, at)) = only.alone
        && at.abs_diff_eq(centre, 1e-6)
    {
        return (centre, per_kg * mass);
    }
    let (low, high) = geoms.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(low, high), g| (low.min(g.low), high.max(g.high)),
    );
    (centre, box_inertia(mass, high - low))
}

/// Gives `body` PyBullet's mass, centre of mass and inertia: `mass` where an `<inertial>`
/// sets one, otherwise its shapes' volume at [`BULLET_DENSITY`].
pub(super) fn set_mass_properties(
    body: &mut BodyDescription,
    geoms: &[BulletGeom],
    mass: Option<f32>,
    inertial_pos: Option<Vec3>,
) {
    let mass = mass.unwrap_or(body.volume() * BULLET_DENSITY);
    let (centre, inertia) = mass_properties(geoms, mass, inertial_pos);
    body.density = None;
    body.mass = Some(mass);
    body.center_of_mass = Some(centre.to_array());
    body.inertia = Some(inertia.to_array());
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Vec3, b: [f32; 3], tolerance: f32) -> bool {
        (a - Vec3::from_array(b)).abs().max_element() < tolerance
    }

    /// The Hopper's torso, a capsule by `fromto` from z = 1.05 to 1.45 m of radius 0.05 m and
    /// 3.665192 kg: its bound is 0.1 + 0.08 m across and 0.5 + 0.08 m tall, so about x and y
    /// m (0.18² + 0.58²) / 12 = 0.305433 * 0.3688 = 0.112644, about z m (0.18² + 0.18²) / 12 =
    /// 0.019792 (PyBullet reports 0.112644 and 0.019792), centred at z = 1.25.
    #[test]
    fn a_fromto_capsule_is_bounded_with_the_margin() {
        let from = Vec3::new(0.0, 0.0, 1.45);
        let to = Vec3::new(0.0, 0.0, 1.05);
        let g = BulletGeom::segment(true, from, to, 0.05, true, Quat::IDENTITY, Vec3::ZERO);
        let (centre, inertia) = mass_properties(&[g], 3.665192, None);
        assert!(close(centre, [0.0, 0.0, 1.25], 1e-6), "{centre}");
        assert!(
            close(inertia, [0.112644, 0.112644, 0.019792], 2e-6),
            "{inertia}"
        );
    }

    /// A capsule by `pos` (0.1, 0, 0) and `size` (0.05, 0.2), turned 0.7 rad about y, of
    /// 3.665192 kg: its box (0.05, 0.05, 0.25) turned has half extents x = 0.05 cos 0.7 + 0.25
    /// sin 0.7 = 0.199297 and z = 0.05 sin 0.7 + 0.25 cos 0.7 = 0.223421, so about x
    /// m (0.1² + 0.446842²) / 12 = 0.064040 and about y m (0.398594² + 0.446842²) / 12 =
    /// 0.109511 (PyBullet: 0.064040, 0.109511, 0.051580), its inertial frame at the body's
    /// origin.
    #[test]
    fn a_turned_capsule_is_bounded_by_its_turned_box_without_a_margin() {
        let rotation = Quat::from_rotation_y(0.7);
        let centre = Vec3::new(0.1, 0.0, 0.0);
        let axis = rotation * Vec3::Z * 0.2;
        let g = BulletGeom::segment(
            true,
            centre - axis,
            centre + axis,
            0.05,
            false,
            rotation,
            Vec3::ZERO,
        );
        let (origin, inertia) = mass_properties(&[g], 3.665192, None);
        assert_eq!(origin, Vec3::ZERO);
        assert!(
            close(inertia, [0.064040, 0.109511, 0.051580], 2e-6),
            "{inertia}"
        );
    }

    /// A cylinder by `fromto` (0, 0, 0) to (0.3, 0, 0.4), radius 0.05, 3.926991 kg: turned
    /// from z onto (0.6, 0, 0.8), its box (0.05, 0.05, 0.25) has half extents x = 0.8 * 0.05 +
    /// 0.6 * 0.25 = 0.19 and z = 0.6 * 0.05 + 0.8 * 0.25 = 0.23, so about x m (0.1² + 0.46²) /
    /// 12 = 0.072518 (PyBullet: 0.072518, 0.116501, 0.050527), centred at its midpoint.
    #[test]
    fn a_fromto_cylinder_is_its_box_turned_onto_its_axis() {
        let g = BulletGeom::segment(
            false,
            Vec3::ZERO,
            Vec3::new(0.3, 0.0, 0.4),
            0.05,
            true,
            Quat::IDENTITY,
            Vec3::ZERO,
        );
        let (centre, inertia) = mass_properties(&[g], 3.926991, None);
        assert!(close(centre, [0.15, 0.0, 0.2], 1e-6), "{centre}");
        assert!(
            close(inertia, [0.072518, 0.116501, 0.050527], 2e-6),
            "{inertia}"
        );
    }

    /// A sphere of radius 0.1 m and 4.18879 kg on its body's origin is a sphere shape alone:
    /// 2/5 m r² = 0.016755. Moved to (0.1, 0, 0.2) it is a compound's child, and the box
    /// bounding it gives m (0.2² + 0.2²) / 12 = 0.027925, with the centre of mass still at the
    /// body's origin (PyBullet: 0.016755 and 0.027925, centres at the origin).
    #[test]
    fn a_sphere_alone_on_its_frame_keeps_its_own_inertia_and_elsewhere_takes_its_box() {
        let at_origin = BulletGeom::sphere(Vec3::ZERO, 0.1, Vec3::ZERO);
        let (_, inertia) = mass_properties(&[at_origin], 4.18879, None);
        assert!(close(inertia, [0.016755; 3], 1e-6), "{inertia}");
        let moved = BulletGeom::sphere(Vec3::new(0.1, 0.0, 0.2), 0.1, Vec3::ZERO);
        let (centre, inertia) = mass_properties(&[moved], 4.18879, None);
        assert_eq!(centre, Vec3::ZERO);
        assert!(close(inertia, [0.027925; 3], 1e-6), "{inertia}");
    }

    /// A cylinder along z on its body's origin (radius 0.05, half-length 0.2, 3.141593 kg) is
    /// a cylinder shape alone: m (3 * 0.05² + 0.4²) / 12 = 0.043851 across and m 0.05² / 2 =
    /// 0.003927 along (PyBullet: 0.043851, 0.043851, 0.003927).
    #[test]
    fn a_cylinder_alone_on_its_frame_keeps_its_own_inertia() {
        let g = BulletGeom::segment(
            false,
            Vec3::new(0.0, 0.0, -0.2),
            Vec3::new(0.0, 0.0, 0.2),
            0.05,
            false,
            Quat::IDENTITY,
            Vec3::ZERO,
        );
        let (_, inertia) = mass_properties(&[g], std::f32::consts::PI, None);
        assert!(
            close(inertia, [0.043851, 0.043851, 0.003927], 1e-6),
            "{inertia}"
        );
    }

    /// Two capsules by `fromto`, (0, 0, 0) to (0, 0, 0.4) and (0, 0, 0) to (0.4, 0, 0), radius
    /// 0.05, 7.330383 kg: the bound is 0.58 by 0.18 by 0.58 m, so m (0.18² + 0.58²) / 12 =
    /// 0.225287 about x and z and m (0.58² + 0.58²) / 12 = 0.410990 about y, and the centre of
    /// mass is the last one's midpoint, (0.2, 0, 0) (PyBullet: the same). An `<inertial pos>`
    /// moves the centre and leaves the box.
    #[test]
    fn a_compound_is_bounded_as_one_box_and_centred_by_its_last_geom() {
        let up = BulletGeom::segment(
            true,
            Vec3::ZERO,
            Vec3::new(0.0, 0.0, 0.4),
            0.05,
            true,
            Quat::IDENTITY,
            Vec3::ZERO,
        );
        let along = BulletGeom::segment(
            true,
            Vec3::ZERO,
            Vec3::new(0.4, 0.0, 0.0),
            0.05,
            true,
            Quat::IDENTITY,
            Vec3::ZERO,
        );
        let (centre, inertia) = mass_properties(&[up, along], 7.330383, None);
        assert!(close(centre, [0.2, 0.0, 0.0], 1e-6), "{centre}");
        assert!(
            close(inertia, [0.225287, 0.410990, 0.225287], 2e-6),
            "{inertia}"
        );
        let pos = Vec3::new(0.3, 0.0, 0.1);
        let (centre, moved) = mass_properties(&[up, along], 7.330383, Some(pos));
        assert_eq!((centre, moved), (pos, inertia));
    }

    /// A box of half extents (0.1, 0.2, 0.3) turned 0.5 rad about y, 48 kg: half extents x =
    /// 0.1 cos 0.5 + 0.3 sin 0.5 = 0.231586 and z = 0.1 sin 0.5 + 0.3 cos 0.5 = 0.311218, so
    /// about x m (0.4² + 0.622436²) / 12 = 2.189700 (PyBullet: 2.189700, 2.407812, 1.498113).
    #[test]
    fn a_turned_box_is_bounded_by_its_turned_self() {
        let rotation = Quat::from_rotation_y(0.5);
        let g = BulletGeom::cuboid(Vec3::ZERO, Vec3::new(0.1, 0.2, 0.3), rotation, Vec3::ZERO);
        let (_, inertia) = mass_properties(&[g], 48.0, None);
        assert!(
            close(inertia, [2.1897, 2.407812, 1.498113], 1e-5),
            "{inertia}"
        );
    }
}
