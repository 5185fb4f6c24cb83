//! Robot files against the built-in robots: the shipped MJCF robots written for this project
//! are the TOML ones, and each reference file (`assets/robots/reference/`) loads and differs
//! from the built-in robot in exactly the listed ways.

use super::*;
use crate::envs::locomotion::robot::{Capsule, builtin_robot};

/// How robot `file` differs from `builtin`, one line per property and pair of values (in no
/// set order), naming the bodies, joints or motors it holds for (in the built-in robot's
/// order): a body's capsules (their ends within `capsule_tolerance` m, either way round),
/// density, mass (within 0.1 %) or friction; a joint's bodies, anchor, axis, range (within 0.01
/// degrees), limit, damping, armature or stiffness; a gear; the root body, the root hinge's
/// point; the torso height the termination reads; the physics step.
fn differences(
    file: &RobotDescription,
    builtin: &RobotDescription,
    capsule_tolerance: f32,
) -> Vec<String> {
    let mut found: Vec<(String, Vec<String>)> = Vec::new();
    let mut note = |what: String, name: &str| match found.iter_mut().find(|(w, _)| *w == what) {
        Some((_, names)) => names.push(name.to_string()),
        None => found.push((what, vec![name.to_string()])),
    };
    let close = |a: [f32; 3], b: [f32; 3], tolerance: f32| {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < tolerance)
    };
    let same_capsules = |a: &[Capsule], b: &[Capsule]| {
        a.len() == b.len()
            && a.iter().zip(b).all(|(p, q)| {
                let near = |x, y| close(x, y, capsule_tolerance);
                p.radius == q.radius
                    && ((near(p.from, q.from) && near(p.to, q.to))
                        || (near(p.from, q.to) && near(p.to, q.from)))
            })
    };
    for (i, b) in builtin.bodies.iter().enumerate() {
        let Some(j) = file.body_index(&b.name) else {
            note("missing".into(), &b.name);
            continue;
        };
        let f = &file.bodies[j];
        if !same_capsules(&f.capsules, &b.capsules) {
            note("capsules".into(), &b.name);
        }
        let (df, db) = (
            f.density.unwrap_or(file.density),
            b.density.unwrap_or(builtin.density),
        );
        if df != db {
            note(format!("density {df} against {db}"), &b.name);
        }
        let (mf, mb) = (file.body_mass(j), builtin.body_mass(i));
        if (mf - mb).abs() > 1e-3 * mb {
            note(format!("mass {:.3} against {:.3} kg", mf, mb), &b.name);
        }
        if f.friction != b.friction {
            note(
                format!("friction {} against {}", f.friction, b.friction),
                &b.name,
            );
        }
    }
    for b in &builtin.joints {
        let Some(f) = file.joints.iter().find(|j| j.name == b.name) else {
            note("missing".into(), &b.name);
            continue;
        };
        if (&f.parent, &f.child) != (&b.parent, &b.child) {
            note(format!("bodies {} and {}", f.parent, f.child), &b.name);
        }
        if !close(f.anchor, b.anchor, 1e-5) || !close(f.axis, b.axis, 1e-5) {
            note("anchor or axis".into(), &b.name);
        }
        if (f.range[0] - b.range[0]).abs() > 1e-2 || (f.range[1] - b.range[1]).abs() > 1e-2 {
            note(
                format!(
                    "range [{:.1}, {:.1}] against [{:.1}, {:.1}] degrees",
                    f.range[0], f.range[1], b.range[0], b.range[1]
                ),
                &b.name,
            );
        }
        let each = [
            ("damping", f.damping, b.damping),
            ("armature", f.armature, b.armature),
            ("stiffness", f.stiffness, b.stiffness),
        ];
        for (what, x, y) in each {
            if (x - y).abs() > 1e-6 {
                note(format!("{what} {x} against {y}"), &b.name);
            }
        }
        if f.limited != b.limited {
            note(
                format!("limited {} against {}", f.limited, b.limited),
                &b.name,
            );
        }
    }
    for b in &builtin.actuators {
        match file.actuators.iter().find(|a| a.joint == b.joint) {
            None => note("no motor".into(), &b.joint),
            Some(f) if f.gear != b.gear => {
                note(format!("gear {} against {}", f.gear, b.gear), &b.joint);
            }
            Some(_) => {}
        }
    }
    if file.root != builtin.root {
        note(format!("root body {}", file.root), &builtin.root);
    }
    if !close(file.root_origin, builtin.root_origin, 1e-5) {
        note(
            format!(
                "root hinge at {:?} against {:?}",
                file.root_origin, builtin.root_origin
            ),
            &builtin.root,
        );
    }
    let height = |r: &RobotDescription| r.root_height.unwrap_or(r.root_origin[2]);
    if (height(file) - height(builtin)).abs() > 1e-5 {
        note(
            format!("torso height {} against {}", height(file), height(builtin)),
            &builtin.root,
        );
    }
    if file.timestep != builtin.timestep {
        note(
            format!(
                "timestep {:?} against {:?}",
                file.timestep, builtin.timestep
            ),
            "option",
        );
    }
    found
        .into_iter()
        .map(|(what, names)| format!("{what}: {}", names.join(", ")))
        .collect()
}

/// The reference files load (those with soft-constraint parameters only when asked), give the
/// built-in robots' observation and action sizes, and differ from the built-in robots in
/// exactly these ways; the parity page says what each one means.
#[test]
fn the_reference_files_differ_from_the_built_in_robots_as_listed() {
    const HOPPER_JOINTS: &str = "thigh_joint, leg_joint, foot_joint";
    const WALKER_JOINTS: &str =
        "thigh_joint, leg_joint, foot_joint, thigh_left_joint, leg_left_joint, foot_left_joint";
    const CHEETAH_JOINTS: &str = "bthigh, bshin, bfoot, fthigh, fshin, ffoot";
    // `settotalmass="14"` scales every density by one factor, and so every mass.
    let cheetah_masses = [
        "density 660.88495 against 1000: torso, bthigh, bshin, bfoot, fthigh, fshin, ffoot",
        "mass 6.250 against 9.457 kg: torso",
        "mass 1.544 against 2.335 kg: bthigh",
        "mass 1.587 against 2.403 kg: bshin",
        "mass 1.095 against 1.658 kg: bfoot",
        "mass 1.438 against 2.176 kg: fthigh",
        "mass 1.201 against 1.818 kg: fshin",
        "mass 0.885 against 1.338 kg: ffoot",
    ];
    let cheetah_springs = [
        "stiffness 240 against 0: bthigh".to_string(),
        "stiffness 180 against 0: bshin, fthigh".to_string(),
        "stiffness 120 against 0: bfoot, fshin".to_string(),
        "stiffness 60 against 0: ffoot".to_string(),
    ];
    let hopper_motors = format!("gear 200 against 100: {HOPPER_JOINTS}");
    let walker_motors = "gear 100 against 30: foot_joint, foot_left_joint".to_string();
    let files: [(&str, &str, &str, bool, Vec<String>); 6] = [
        (
            "hopper",
            "pybullet/hopper.xml",
            include_str!("../../../../assets/robots/reference/pybullet/hopper.xml"),
            true,
            vec![
                "friction 0.8 against 0.9: torso, thigh, leg".into(),
                "friction 0.8 against 2: foot".into(),
                format!("armature 1 against 0: {HOPPER_JOINTS}"),
                hopper_motors.clone(),
                "timestep Some(0.002) against None: option".into(),
            ],
        ),
        (
            "walker2d",
            "pybullet/walker2d.xml",
            include_str!("../../../../assets/robots/reference/pybullet/walker2d.xml"),
            false,
            vec![
                "friction 0.8 against 0.9: torso, thigh, leg, foot, thigh_left, leg_left".into(),
                "friction 0.8 against 1.9: foot_left".into(),
                format!("armature 0.01 against 0: {WALKER_JOINTS}"),
                walker_motors.clone(),
                "timestep Some(0.002) against None: option".into(),
            ],
        ),
        (
            "halfcheetah",
            "pybullet/half_cheetah.xml",
            include_str!("../../../../assets/robots/reference/pybullet/half_cheetah.xml"),
            true,
            [
                cheetah_masses.iter().map(|m| m.to_string()).collect(),
                vec![format!("friction 0.8 against 0.4: torso, {CHEETAH_JOINTS}")],
                vec![
                    "range [-85.9, 45.8] against [-57.3, 40.1] degrees: fthigh".into(),
                    "range [-68.8, 63.0] against [-68.8, 49.8] degrees: fshin".into(),
                    "range [-177.6, -17.2] against [-28.6, 28.6] degrees: ffoot".into(),
                    format!("armature 0.1 against 0: {CHEETAH_JOINTS}"),
                ],
                cheetah_springs.to_vec(),
                vec![
                    "gear 120 against 140: fthigh".into(),
                    "timestep Some(0.01) against None: option".into(),
                ],
            ]
            .concat(),
        ),
        (
            "hopper",
            "gymnasium/hopper.xml",
            include_str!("../../../../assets/robots/reference/gymnasium/hopper.xml"),
            true,
            vec![
                format!("armature 1 against 0: {HOPPER_JOINTS}"),
                hopper_motors,
                "timestep Some(0.002) against None: option".into(),
            ],
        ),
        (
            "walker2d",
            "gymnasium/walker2d.xml",
            include_str!("../../../../assets/robots/reference/gymnasium/walker2d.xml"),
            false,
            vec![
                format!("armature 0.01 against 0: {WALKER_JOINTS}"),
                walker_motors,
                "timestep Some(0.002) against None: option".into(),
            ],
        ),
        (
            "halfcheetah",
            "gymnasium/half_cheetah.xml",
            include_str!("../../../../assets/robots/reference/gymnasium/half_cheetah.xml"),
            true,
            [
                cheetah_masses.iter().map(|m| m.to_string()).collect(),
                vec![format!("armature 0.1 against 0: {CHEETAH_JOINTS}")],
                cheetah_springs.to_vec(),
                vec![
                    "gear 120 against 140: fthigh".into(),
                    "timestep Some(0.01) against None: option".into(),
                ],
            ]
            .concat(),
        ),
    ];
    for (name, file, text, soft, expected) in files {
        let builtin = builtin_robot(name).unwrap();
        let refused = robot_from_mjcf(text, file, &builtin, MjcfOptions::default());
        assert_eq!(refused.is_err(), soft, "{file}");
        if let Err(e) = refused {
            assert!(e.to_string().contains("env.mjcf_soft_constraints"), "{e}");
        }
        let robot = robot_from_mjcf(text, file, &builtin, super::tests::IGNORE_SOFT)
            .unwrap_or_else(|e| panic!("{file}: {e}"));
        // The built-in robots give capsule ends to four decimals.
        let mut found = differences(&robot, &builtin, 6e-5);
        let mut expected = expected;
        found.sort();
        expected.sort();
        assert_eq!(found, expected, "{file}:\n{}", found.join("\n"));
        assert_eq!(robot.observation_dim(), builtin.observation_dim(), "{file}");
        assert_eq!(robot.actuators.len(), builtin.actuators.len(), "{file}");
    }
}

/// Each shipped MJCF robot written for this project is its TOML robot: no difference in any
/// body, capsule (ends within 1e-5 m), joint, gear or root, and the same observation size.
#[test]
fn the_mjcf_robots_are_the_toml_robots() {
    for (name, xml) in [
        (
            "hopper",
            include_str!("../../../../assets/robots/hopper.xml"),
        ),
        (
            "walker2d",
            include_str!("../../../../assets/robots/walker2d.xml"),
        ),
        (
            "halfcheetah",
            include_str!("../../../../assets/robots/halfcheetah.xml"),
        ),
    ] {
        let toml = builtin_robot(name).unwrap();
        let file = format!("{name}.xml");
        let xml = robot_from_mjcf(xml, &file, &toml, MjcfOptions::default()).unwrap();
        assert_eq!(
            differences(&xml, &toml, 1e-5),
            Vec::<String>::new(),
            "{name}"
        );
        assert_eq!(xml.bodies.len(), toml.bodies.len(), "{name}");
        assert_eq!(xml.joints.len(), toml.joints.len(), "{name}");
        assert_eq!(xml.actuators, toml.actuators, "{name}");
        assert_eq!(xml.observation_dim(), toml.observation_dim(), "{name}");
    }
}

/// PyBullet's reading of pybullet_data's three files builds each link as PyBullet 3.2.7's
/// `loadMJCF` does: its mass, principal moments and centre of mass within 1e-4 (relative for
/// masses and moments, metres for the centre) of `getDynamicsInfo`'s and `getLinkState`'s
/// (`assets/robots/reference/pybullet/dynamics.json`, from `benches/parity/pybullet_bodies.py`),
/// with no joint damping, armature or stiffness, the built-in robot's gears and the
/// environment's gravity and timestep.
#[test]
fn pybullets_reading_of_the_reference_files_is_pybullets() {
    #[derive(serde::Deserialize)]
    struct Link {
        mass: f32,
        inertia: [f32; 3],
        center_of_mass: [f32; 3],
    }
    #[derive(serde::Deserialize)]
    struct Measured {
        files: std::collections::HashMap<String, std::collections::HashMap<String, Link>>,
    }
    let measured: Measured = serde_json::from_str(include_str!(
        "../../../../assets/robots/reference/pybullet/dynamics.json"
    ))
    .unwrap();
    let pybullet = MjcfOptions {
        reading: MjcfReading::Pybullet,
        ..MjcfOptions::default()
    };
    for (name, file, text) in [
        (
            "hopper",
            "hopper.xml",
            include_str!("../../../../assets/robots/reference/pybullet/hopper.xml"),
        ),
        (
            "walker2d",
            "walker2d.xml",
            include_str!("../../../../assets/robots/reference/pybullet/walker2d.xml"),
        ),
        (
            "halfcheetah",
            "half_cheetah.xml",
            include_str!("../../../../assets/robots/reference/pybullet/half_cheetah.xml"),
        ),
    ] {
        let builtin = builtin_robot(name).unwrap();
        let robot = robot_from_mjcf(text, file, &builtin, pybullet).unwrap();
        let links = &measured.files[file];
        assert_eq!(robot.bodies.len(), links.len(), "{file}");
        let relative = |a: f32, b: f32| (a - b).abs() <= 1e-4 * b.abs().max(1e-3);
        for body in &robot.bodies {
            let link = &links[&body.name];
            let (mass, inertia) = (body.mass.unwrap(), body.inertia.unwrap());
            let centre = body.center_of_mass.unwrap();
            assert!(relative(mass, link.mass), "{file} {}: {mass}", body.name);
            for k in 0..3 {
                assert!(
                    relative(inertia[k], link.inertia[k]),
                    "{file} {}: {inertia:?} against {:?}",
                    body.name,
                    link.inertia
                );
                assert!(
                    (centre[k] - link.center_of_mass[k]).abs() < 1e-4,
                    "{file} {}: {centre:?} against {:?}",
                    body.name,
                    link.center_of_mass
                );
            }
        }
        for joint in &robot.joints {
            assert_eq!(
                (joint.damping, joint.armature, joint.stiffness),
                (0.0, 0.0, 0.0),
                "{file} {}",
                joint.name
            );
        }
        assert_eq!(robot.actuators, builtin.actuators, "{file}");
        assert_eq!((robot.gravity, robot.timestep), (None, None), "{file}");
    }
}
