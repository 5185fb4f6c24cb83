//! The MJCF importer by hand: a two-link chain, the elements it reads, and what it refuses.

use super::*;
use crate::envs::locomotion::robot::builtin_robot;

fn load(text: &str) -> Result<RobotDescription> {
    robot_from_mjcf(
        text,
        "test.xml",
        &builtin_robot("hopper").unwrap(),
        MjcfOptions::default(),
    )
}

/// MuJoCo's reading with the soft-constraint parameters ignored.
pub(super) const IGNORE_SOFT: MjcfOptions = MjcfOptions {
    reading: MjcfReading::Mujoco,
    soft_constraints: MjcfSoftConstraints::Ignore,
};

fn refused(text: &str, needles: &[&str]) {
    let err = load(text).unwrap_err().to_string();
    assert!(err.contains("test.xml"), "{err}");
    for needle in needles {
        assert!(err.contains(needle), "`{needle}` not in: {err}");
    }
}

/// A torso on the planar root and one leg on a hinge, written by hand.
const TWO_LINKS: &str = r#"<mujoco model="two">
  <compiler angle="radian"/>
  <default>
<joint damping="0.5"/>
<geom type="capsule" density="500" friction="0.7 0.1 0.1"/>
  </default>
  <worldbody>
<body name="torso" pos="0 0 1">
  <joint name="rootx" type="slide" axis="1 0 0" limited="false" damping="0"/>
  <joint name="rootz" type="slide" axis="0 0 1" limited="false" damping="0"/>
  <joint name="rooty" type="hinge" axis="0 1 0" pos="0 0 0.1" limited="false" damping="0"/>
  <geom fromto="-0.2 0 0 0.2 0 0" size="0.05"/>
  <body name="foot" pos="0.2 0 0">
    <joint name="knee" axis="0 -1 0" range="-1.5707963 0.5"/>
    <geom pos="0 0 -0.25" size="0.04 0.25"/>
  </body>
</body>
  </worldbody>
  <actuator><motor joint="knee" gear="60"/></actuator>
</mujoco>"#;

/// PyBullet's reading of the two-link chain: the file's density (500) and joint damping are not
/// read, the torso (a capsule by `fromto`, radius 0.05, 0.4 long, so 1000 (pi r^2 0.4 + 4/3 pi
/// r^3) = 3.665191 kg) takes the box bounding it with Bullet's 0.04 m margin, 0.58 by 0.18 by
/// 0.18 m: m (0.18^2 + 0.18^2) / 12 = 0.019792 about x and m (0.58^2 + 0.18^2) / 12 = 0.112644
/// about y and z. The foot's `<inertial>` gives its mass (2 kg) and centre; its `diaginertia`
/// is not read, and its capsule by `pos` and `size` (radius 0.04, half-length 0.25) is bounded
/// by its box without a margin, 0.08 by 0.08 by 0.58 m: 2 (0.08^2 + 0.58^2) / 12 = 0.057133.
/// The knee is driven at the environment's own gear for it (the Hopper drives no `knee`, so
/// the file is refused until the joint is named as the Hopper names one).
#[test]
fn pybullets_reading_of_the_two_link_chain_by_hand() {
    let pybullet = MjcfOptions {
        reading: MjcfReading::Pybullet,
        ..MjcfOptions::default()
    };
    let hopper = builtin_robot("hopper").unwrap();
    let with_inertial = TWO_LINKS.replace(
        r#"<geom pos="0 0 -0.25" size="0.04 0.25"/>"#,
        r#"<geom pos="0 0 -0.25" size="0.04 0.25"/>
    <inertial pos="0 0 -0.1" mass="2" diaginertia="1 1 1"/>"#,
    );
    let err = robot_from_mjcf(&with_inertial, "test.xml", &hopper, pybullet).unwrap_err();
    assert!(err.to_string().contains("joint `knee`"), "{err}");
    let named = with_inertial.replace(r#""knee""#, r#""foot_joint""#);
    let robot = robot_from_mjcf(&named, "test.xml", &hopper, pybullet).unwrap();
    let close = |a: [f32; 3], b: [f32; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 2e-6);
    let torso = &robot.bodies[0];
    assert!((torso.mass.unwrap() - 3.665191).abs() < 1e-5, "{torso:?}");
    assert!(
        close(torso.inertia.unwrap(), [0.019792, 0.112644, 0.112644]),
        "{torso:?}"
    );
    assert!(
        close(torso.center_of_mass.unwrap(), [0.0, 0.0, 1.0]),
        "{torso:?}"
    );
    let foot = &robot.bodies[1];
    assert_eq!(foot.mass, Some(2.0));
    assert!(
        close(foot.center_of_mass.unwrap(), [0.2, 0.0, 0.9]),
        "{foot:?}"
    );
    assert!(
        close(foot.inertia.unwrap(), [0.057133, 0.057133, 0.002133]),
        "{foot:?}"
    );
    assert_eq!(
        (robot.joints[0].damping, robot.actuators[0].gear),
        (0.0, 100.0)
    );
    // The root's hinge acts where PyBullet reads the torso, at its centre of mass, only in
    // global coordinates; here it stays at the file's hinge.
    assert_eq!(robot.root_origin, [0.0, 0.0, 1.1]);
    // A body without a joint is a link of its own in PyBullet, which this reading refuses.
    let welded = named.replace(
        r#"<geom pos="0 0 -0.25" size="0.04 0.25"/>"#,
        r#"<geom pos="0 0 -0.25" size="0.04 0.25"/>
    <body name="toe" pos="0 0 -0.5"><geom type="sphere" size="0.03"/></body>"#,
    );
    let err = robot_from_mjcf(&welded, "test.xml", &hopper, pybullet).unwrap_err();
    assert!(err.to_string().contains("body `toe` has no joint"), "{err}");
}

#[test]
fn a_two_link_chain_by_hand() {
    let robot = load(TWO_LINKS).unwrap();
    assert_eq!(robot.name, "hopper", "the environment's name");
    assert_eq!(robot.root, "torso");
    assert_eq!(robot.root_origin, [0.0, 0.0, 1.1]);
    let torso = &robot.bodies[0];
    assert_eq!(torso.capsules[0].from, [-0.2, 0.0, 1.0]);
    assert_eq!(torso.capsules[0].to, [0.2, 0.0, 1.0]);
    assert_eq!((torso.density, torso.friction), (Some(500.0), 0.7));
    // The foot hangs from its body origin (0.2, 0, 1): a vertical capsule from 1 down to 0.5.
    let foot = &robot.bodies[1];
    let [from, to] = [foot.capsules[0].from, foot.capsules[0].to];
    assert!(
        (from[0] - 0.2).abs() < 1e-6 && (from[2] - 0.5).abs() < 1e-6,
        "{from:?}"
    );
    assert!(
        (to[0] - 0.2).abs() < 1e-6 && (to[2] - 1.0).abs() < 1e-6,
        "{to:?}"
    );
    assert_eq!(foot.capsules[0].radius, 0.04);
    let knee = &robot.joints[0];
    assert_eq!(
        (knee.parent.as_str(), knee.child.as_str()),
        ("torso", "foot")
    );
    assert_eq!(knee.anchor, [0.2, 0.0, 1.0]);
    assert_eq!(knee.axis, [0.0, -1.0, 0.0]);
    assert!(
        (knee.range[0] + 90.0).abs() < 1e-4,
        "radians to degrees: {:?}",
        knee.range
    );
    assert!((knee.range[1] - 0.5f32.to_degrees()).abs() < 1e-4);
    assert_eq!(knee.damping, 0.5);
    assert_eq!(robot.actuators[0].gear, 60.0);
    // Masses from the geoms at the file's density: 500 (pi r^2 L + 4/3 pi r^3).
    let pi = std::f32::consts::PI;
    let torso_mass = 500.0 * (pi * 0.05f32.powi(2) * 0.4 + 4.0 / 3.0 * pi * 0.05f32.powi(3));
    let foot_mass = 500.0 * (pi * 0.04f32.powi(2) * 0.5 + 4.0 / 3.0 * pi * 0.04f32.powi(3));
    assert!((robot.body_mass(0) - torso_mass).abs() < 1e-5);
    assert!((robot.body_mass(1) - foot_mass).abs() < 1e-5);
    // The foot's inertia about its own axis, as rapier computes it from the collider the
    // builder makes: the cylinder's m r^2 / 2 plus the two hemispheres' 2 (2/5) m r^2.
    let capsule =
        bevy_rapier3d::rapier::geometry::SharedShape::capsule(from.into(), to.into(), 0.04);
    let props = capsule.mass_properties(500.0);
    let (r, cylinder) = (0.04f32, 500.0 * pi * 0.04f32.powi(2) * 0.5);
    let spheres = 500.0 * 4.0 / 3.0 * pi * r.powi(3);
    let about_axis = cylinder * r * r / 2.0 + spheres * 2.0 / 5.0 * r * r;
    let principal = props.principal_inertia();
    let smallest = principal.x.min(principal.y).min(principal.z);
    assert!((props.mass() - foot_mass).abs() < 1e-5);
    assert!(
        (smallest - about_axis).abs() < 1e-7,
        "{principal:?} against {about_axis}"
    );
}

/// What changes the physics and is not read is refused by name and line: a default joint's
/// armature, which reaches the planar root's joints (line 4; a hinge's own is read), a geom's
/// contact softness, an ellipsoid, a contact section, an option rapier has no setting for.
#[test]
fn what_it_does_not_support_is_refused_with_its_name_and_line() {
    let armature = TWO_LINKS.replace(
        r#"<joint damping="0.5"/>"#,
        r#"<joint damping="0.5" armature="1"/>"#,
    );
    refused(&armature, &["line 4", "armature=\"1\"", "set it to 0"]);
    let armature_zero = TWO_LINKS.replace(
        r#"<joint damping="0.5"/>"#,
        r#"<joint damping="0.5" armature="0"/>"#,
    );
    assert!(load(&armature_zero).is_ok());
    let knee_armature = TWO_LINKS.replace(
        r#"<joint name="knee" axis="0 -1 0""#,
        r#"<joint name="knee" armature="0.25" axis="0 -1 0""#,
    );
    assert_eq!(load(&knee_armature).unwrap().joints[0].armature, 0.25);
    assert_eq!(load(TWO_LINKS).unwrap().joints[0].armature, 0.0);
    refused(
        &TWO_LINKS.replace(r#"density="500""#, r#"density="500" solimp="0.9 0.95""#),
        &["line 5", "<geom> solimp"],
    );
    refused(
        &TWO_LINKS.replace(
            r#"<geom pos="0 0 -0.25" size="0.04 0.25"/>"#,
            r#"<geom type="ellipsoid" size="0.04 0.04 0.1"/>"#,
        ),
        &["line 15", "`ellipsoid` geom"],
    );
    refused(
        &TWO_LINKS.replace(
            r#"<geom pos="0 0 -0.25" size="0.04 0.25"/>"#,
            r#"<geom type="box" size="0.04 0.25"/>"#,
        ),
        &["line 15", "3 size number(s)"],
    );
    refused(
        &TWO_LINKS.replace(
            "<worldbody>",
            "<contact><exclude body1=\"torso\" body2=\"foot\"/></contact>\n  <worldbody>",
        ),
        &["line 7", "`contact` section"],
    );
    refused(
        &TWO_LINKS.replace("<default>", "<option viscosity=\"0.1\"/>\n  <default>"),
        &["line 3", "viscosity=\"0.1\""],
    );
    // Rapier integrates every robot its own way: MuJoCo's integrator names are read, not
    // refused.
    assert!(
        load(&TWO_LINKS.replace("<default>", "<option integrator=\"RK4\"/>\n  <default>")).is_ok()
    );
    refused(
        &TWO_LINKS.replace(
            "<default>",
            "<option integrator=\"leapfrog\"/>\n  <default>",
        ),
        &["line 3", "integrator=\"leapfrog\""],
    );
    refused(
        &TWO_LINKS.replace(r#"range="-1.5707963 0.5""#, ""),
        &["joint `knee` has no range"],
    );
    refused("<robot/>", &["not an MJCF file"]);
    refused("<mujoco", &["not XML"]);
}

/// The other geoms by hand: the foot as a sphere at its own centre, a box turned 90 degrees
/// about y, and a cylinder by `fromto`, each weighing its volume at density 500.
#[test]
fn sphere_box_and_cylinder_geoms_by_hand() {
    let text = TWO_LINKS.replace(
        r#"<geom pos="0 0 -0.25" size="0.04 0.25"/>"#,
        r#"<geom type="sphere" pos="0 0 -0.25" size="0.1"/>
    <geom type="box" pos="0 0 -0.5" size="0.1 0.2 0.3" axisangle="0 1 0 1.5707963"/>
    <geom type="cylinder" fromto="0 0 -0.5 0 0 -0.9" size="0.05"/>"#,
    );
    let robot = load(&text).unwrap();
    let foot = &robot.bodies[1];
    assert!(foot.capsules.is_empty());
    assert_eq!(foot.spheres[0].center, [0.2, 0.0, 0.75]);
    assert_eq!(foot.spheres[0].radius, 0.1);
    let cuboid = &foot.boxes[0];
    assert_eq!(cuboid.center, [0.2, 0.0, 0.5]);
    assert_eq!(cuboid.half_size, [0.1, 0.2, 0.3]);
    let rotation = bevy::math::Quat::from_array(cuboid.rotation);
    assert!((rotation * Vec3::X - Vec3::NEG_Z).length() < 1e-6);
    let near =
        |a: [f32; 3], b: [f32; 3]| (Vec3::from_array(a) - Vec3::from_array(b)).length() < 1e-6;
    assert!(near(foot.cylinders[0].from, [0.2, 0.0, 0.5]));
    assert!(near(foot.cylinders[0].to, [0.2, 0.0, 0.1]));
    use std::f32::consts::PI;
    let volume = 4.0 / 3.0 * PI * 0.001 + 8.0 * 0.1 * 0.2 * 0.3 + PI * 0.05 * 0.05 * 0.4;
    assert!((robot.body_mass(1) - 500.0 * volume).abs() < 1e-3);
    refused(
        &TWO_LINKS.replace(
            r#"<geom pos="0 0 -0.25" size="0.04 0.25"/>"#,
            r#"<geom type="sphere" fromto="0 0 0 0 0 -0.5" size="0.1"/>"#,
        ),
        &["line 15", "fromto on a `sphere` geom"],
    );
}

/// A hinge's stiffness and spring reference (radians here) are read; `settotalmass` scales
/// every density by one factor; `option` gives the robot its gravity and its longest substep,
/// and MuJoCo's default gravity stays the environment's.
#[test]
fn stiffness_total_mass_gravity_and_timestep_by_hand() {
    let stiff = TWO_LINKS.replace(
        r#"<joint name="knee" axis="0 -1 0""#,
        r#"<joint name="knee" stiffness="30" springref="0.1" axis="0 -1 0""#,
    );
    let knee = &load(&stiff).unwrap().joints[0];
    assert_eq!(knee.stiffness, 30.0);
    assert!(
        knee.limited,
        "a hinge is limited unless the file says otherwise"
    );
    assert!((knee.spring_reference - 0.1f32.to_degrees()).abs() < 1e-4);
    let free = TWO_LINKS.replace(
        r#"<joint name="knee""#,
        r#"<joint name="knee" limited="false""#,
    );
    let knee = &load(&free).unwrap().joints[0];
    assert!(!knee.limited);
    assert!(
        (knee.range[1] - 0.5f32.to_degrees()).abs() < 1e-4,
        "the range still scales it"
    );
    let plain = load(TWO_LINKS).unwrap();
    let mass = |r: &RobotDescription| (0..r.bodies.len()).map(|b| r.body_mass(b)).sum::<f32>();
    let heavy = load(&TWO_LINKS.replace(
        r#"<compiler angle="radian"/>"#,
        r#"<compiler angle="radian" settotalmass="20"/>"#,
    ))
    .unwrap();
    assert!((mass(&heavy) - 20.0).abs() < 1e-4, "{}", mass(&heavy));
    let ratio = |r: &RobotDescription| r.body_mass(0) / r.body_mass(1);
    assert!((ratio(&heavy) - ratio(&plain)).abs() < 1e-5);
    assert_eq!((plain.gravity, plain.timestep), (None, None));
    let moon = load(&TWO_LINKS.replace(
        "<default>",
        "<option gravity=\"0 0 -1.62\" timestep=\"0.002\"/>\n  <default>",
    ))
    .unwrap();
    assert_eq!(moon.gravity, Some([0.0, 0.0, -1.62]));
    assert_eq!(moon.timestep, Some(0.002));
    let earth =
        load(&TWO_LINKS.replace("<default>", "<option gravity=\"0 0 -9.81\"/>\n  <default>"));
    assert_eq!(earth.unwrap().gravity, None);
    refused(
        &TWO_LINKS.replace("<default>", "<option timestep=\"0\"/>\n  <default>"),
        &["line 3", "timestep=\"0\""],
    );
}

/// A body with no joint is welded to its parent, as MuJoCo does: its geoms join the parent's
/// body and its children hang on the parent. An unnamed body is named after its parent and
/// its place in the file.
#[test]
fn a_body_without_a_joint_is_welded_and_an_unnamed_one_named() {
    let text = TWO_LINKS
        .replace(
            r#"<body name="foot" pos="0.2 0 0">"#,
            r#"<body name="bracket" pos="0.1 0 0">
    <geom type="sphere" size="0.03"/>
    <body name="foot" pos="0.1 0 0">"#,
        )
        .replace(
            r#"<geom pos="0 0 -0.25" size="0.04 0.25"/>"#,
            r#"<geom pos="0 0 -0.25" size="0.04 0.25"/>
    <body pos="0 0 -0.5">
      <joint name="toe" axis="0 1 0" range="-0.5 0.5"/>
      <geom type="sphere" size="0.02"/>
    </body>"#,
        )
        .replace(
            "</body>\n</body>\n  </worldbody>",
            "</body>\n</body>\n</body>\n  </worldbody>",
        );
    let robot = load(&text).unwrap();
    let names: Vec<&str> = robot.bodies.iter().map(|b| b.name.as_str()).collect();
    assert_eq!(names, ["torso", "foot", "foot_body3"]);
    let torso = &robot.bodies[0];
    assert_eq!((torso.capsules.len(), torso.spheres.len()), (1, 1));
    assert_eq!(torso.spheres[0].center, [0.1, 0.0, 1.0]);
    let knee = &robot.joints[0];
    assert_eq!(
        (knee.parent.as_str(), knee.child.as_str()),
        ("torso", "foot")
    );
    assert_eq!(
        knee.anchor,
        [0.2, 0.0, 1.0],
        "where the welded frames put it"
    );
    let toe = &robot.joints[1];
    assert_eq!(
        (toe.parent.as_str(), toe.child.as_str()),
        ("foot", "foot_body3")
    );
    assert_eq!(robot.bodies[2].spheres[0].center, [0.2, 0.0, 0.5]);
}

/// Gymnasium's `ant.xml` as a user's file: a free torso (a sphere, with the four welded hip
/// capsules), eight hinges on four unnamed lower legs, geom margins as contact skins, and its
/// option timestep. The torso by hand at density 5: a sphere of radius 0.25 and four capsules of
/// radius 0.08 along 0.2 * sqrt(2) m, 5 (4/3 pi 0.25^3 + 4 (pi 0.08^2 0.28284 + 4/3 pi 0.08^3))
/// = 0.48388 kg.
#[test]
fn gymnasiums_ant_loads_with_a_free_root() {
    let ant = crate::envs::locomotion::robot_file::builtin_ant().unwrap();
    assert_eq!(
        ant.root_joint,
        crate::envs::locomotion::robot::RootJoint::Free
    );
    assert_eq!(
        (ant.bodies.len(), ant.joints.len(), ant.actuators.len()),
        (9, 8, 8)
    );
    assert_eq!(ant.root_origin, [0.0, 0.0, 0.75]);
    assert_eq!(
        ant.contacts.feet,
        ["aux_1_body3", "aux_2_body6", "aux_3_body9", "aux_4_body12"]
    );
    let torso = &ant.bodies[0];
    assert_eq!((torso.spheres.len(), torso.capsules.len()), (1, 4));
    assert!(
        (ant.body_mass(0) - 0.48388).abs() < 1e-4,
        "{}",
        ant.body_mass(0)
    );
    assert!(ant.bodies.iter().all(|b| b.contact_skin == 0.01));
    assert!(
        ant.joints
            .iter()
            .all(|j| j.armature == 1.0 && j.damping == 1.0 && j.limited)
    );
    assert_eq!(ant.joints[1].axis, [-1.0, 1.0, 0.0]);
    assert_eq!(ant.timestep, Some(0.01));
    assert!(ant.actuators.iter().all(|a| a.gear == 150.0));
    let spec = crate::envs::locomotion::model::RobotModel::new(ant).spec();
    assert_eq!(
        (spec.observation_dim, spec.action_dim, spec.substeps),
        (28, 8, 4)
    );
}

/// A slide joint below the root reads its range in metres whatever the compiler's angle unit,
/// and a ball joint is refused by its type.
#[test]
fn a_slide_joint_keeps_its_range_in_metres() {
    let slide = TWO_LINKS
        .replace(
            r#"<compiler angle="radian"/>"#,
            r#"<compiler angle="degree"/>"#,
        )
        .replace(
            r#"<joint name="knee" axis="0 -1 0" range="-1.5707963 0.5"/>"#,
            r#"<joint name="knee" type="slide" axis="0 0 1" range="-0.1 0.2"/>"#,
        );
    let knee = &load(&slide).unwrap().joints[0];
    assert_eq!(knee.kind, crate::envs::locomotion::robot::JointKind::Slide);
    assert_eq!(knee.range, [-0.1, 0.2]);
    assert_eq!(knee.to_simulation(0.2), 0.2);
    refused(
        &slide.replace(r#"name="knee" type="slide""#, r#"name="knee" type="ball""#),
        &["line 14", "a `ball` joint is not supported below the root"],
    );
}

/// With `coordinate="global"` every position is a world position: the two-link chain written
/// that way (the knee and the foot's capsule at their world points) is the same robot, but for
/// its planar root's hinge, which the rules read the torso at: at the torso's centre (0, 0, 1),
/// where PyBullet reads a global-coordinate torso, and not at the file's (0, 0, 1.1).
#[test]
fn global_coordinates_are_world_positions() {
    let global = TWO_LINKS
        .replace(
            r#"<compiler angle="radian"/>"#,
            r#"<compiler angle="radian" coordinate="global"/>"#,
        )
        .replace(r#"pos="0 0 0.1" limited"#, r#"pos="0 0 1.1" limited"#)
        .replace(
            r#"<geom fromto="-0.2 0 0 0.2 0 0" size="0.05"/>"#,
            r#"<geom fromto="-0.2 0 1 0.2 0 1" size="0.05"/>"#,
        )
        .replace(
            r#"<body name="foot" pos="0.2 0 0">"#,
            r#"<body name="foot" pos="0.2 0 1">"#,
        )
        .replace(
            r#"<joint name="knee" axis"#,
            r#"<joint name="knee" pos="0.2 0 1" axis"#,
        )
        .replace(
            r#"<geom pos="0 0 -0.25" size="0.04 0.25"/>"#,
            r#"<geom pos="0.2 0 0.75" size="0.04 0.25"/>"#,
        );
    assert_ne!(global, TWO_LINKS);
    let (local, global) = (load(TWO_LINKS).unwrap(), load(&global).unwrap());
    assert_eq!(local.root_origin, [0.0, 0.0, 1.1]);
    assert_eq!(global.root_origin, [0.0, 0.0, 1.0]);
    assert_eq!(global.joints, local.joints);
    for (g, l) in global.bodies.iter().zip(&local.bodies) {
        for (a, b) in g.capsules.iter().zip(&l.capsules) {
            let close =
                |x: [f32; 3], y: [f32; 3]| x.iter().zip(y).all(|(p, q)| (p - q).abs() < 1e-6);
            assert!(
                close(a.from, b.from) && close(a.to, b.to),
                "{a:?} against {b:?}"
            );
        }
    }
}

/// MuJoCo's soft-constraint parameters are refused with the key that loads them, and with that
/// key set they are read and change nothing of the robot.
#[test]
fn soft_constraints_load_only_when_asked() {
    let soft = TWO_LINKS
        .replace(
            r#"density="500" friction"#,
            r#"density="500" solref="0.02 1" solimp="0.9 0.95 0.001" friction"#,
        )
        .replace(
            r#"<joint damping="0.5"/>"#,
            r#"<joint damping="0.5" solreflimit="0.02 1" solimplimit="0 0.8 0.03"/>"#,
        );
    refused(
        &soft,
        &[
            "line 4",
            "solimplimit=\"0 0.8 0.03\"",
            "env.mjcf_soft_constraints",
        ],
    );
    let rules = builtin_robot("hopper").unwrap();
    let ignored = robot_from_mjcf(&soft, "test.xml", &rules, IGNORE_SOFT).unwrap();
    assert_eq!(ignored, load(TWO_LINKS).unwrap());
}

/// An `<inertial>` is refused, unless `inertiafromgeom="true"`, under which MuJoCo itself takes
/// every mass from the geoms and does not read it.
#[test]
fn an_inertial_is_read_as_mujoco_reads_it() {
    let inertial = TWO_LINKS.replace(
        r#"<geom pos="0 0 -0.25" size="0.04 0.25"/>"#,
        r#"<geom pos="0 0 -0.25" size="0.04 0.25"/><inertial pos="0 0 0" mass="10"/>"#,
    );
    refused(&inertial, &["line 15", "<inertial>", "inertiafromgeom"]);
    let from_geoms = inertial.replace(
        r#"<compiler angle="radian"/>"#,
        r#"<compiler angle="radian" inertiafromgeom="true"/>"#,
    );
    assert_eq!(load(&from_geoms).unwrap(), load(TWO_LINKS).unwrap());
}
