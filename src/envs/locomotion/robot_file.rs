//! A robot file of the user's (`env.robot`): MJCF or the crate's TOML description, under the
//! environment's own rules.

use crate::config::MjcfOptions;
use crate::envs::locomotion::mjcf::robot_from_mjcf;
use crate::envs::locomotion::robot::{ContactRules, RobotDescription, RootJoint, Termination};
use crate::error::{Error, Result};

/// The `ant` environment's robot: Gymnasium's `ant.xml` (shipped in `assets/robots/`), under
/// Roboschool's Ant rules ([`ant_rules`]).
pub fn builtin_ant() -> Result<RobotDescription> {
    robot_from_mjcf(
        include_str!("../../../assets/robots/ant.xml"),
        "assets/robots/ant.xml",
        &ant_rules(),
        MjcfOptions::default(),
    )
}

/// Roboschool's Ant (`AntBulletEnv`): power factor 2.5, an episode fails once the torso is at
/// or below 0.26 m, and the feet, whose contacts are observed, are the robot's leaf bodies
/// ([`ContactRules::leaf_feet`]), whatever a file names them. No pitch limit: a free robot
/// may turn as it likes.
pub fn ant_rules() -> RobotDescription {
    RobotDescription {
        name: "ant".into(),
        density: 1000.0,
        power: 2.5,
        root: String::new(),
        root_joint: RootJoint::Free,
        root_origin: [0.0; 3],
        termination: Termination {
            min_torso_z: 0.26,
            max_abs_pitch: f32::MAX,
        },
        contacts: ContactRules {
            leaf_feet: true,
            ..ContactRules::default()
        },
        bodies: Vec::new(),
        joints: Vec::new(),
        actuators: Vec::new(),
        gravity: None,
        timestep: None,
        root_height: None,
    }
}

/// A robot of the user's for a locomotion environment whose own robot is `rules`: an MJCF
/// file (`.xml`, [`robot_from_mjcf`]) or a
/// TOML description, with `rules`' power factor, termination and contact rules either way,
/// and `rules`' name (the environment's, which checkpoints find it by). `mjcf` says how an
/// MJCF file is read; a TOML file is refused with anything but the default, which it would
/// not read.
pub fn load_robot(
    path: &std::path::Path,
    rules: &RobotDescription,
    mjcf: MjcfOptions,
) -> Result<RobotDescription> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let file = path.display().to_string();
    let mut robot = if path.extension().is_some_and(|x| x == "xml") {
        robot_from_mjcf(&text, &file, rules, mjcf)?
    } else if mjcf != MjcfOptions::default() {
        return Err(Error::Robot {
            file,
            reason: "env.mjcf_reading and env.mjcf_soft_constraints say how an MJCF file (.xml) \
                     is read, and this is a TOML robot: leave them out"
                .into(),
        });
    } else {
        let mut robot = RobotDescription::parse(&text, &file)?;
        robot.power = rules.power;
        robot.termination = rules.termination.clone();
        let robot = robot.with_contact_rules(&rules.contacts);
        robot.validate().map_err(|reason| Error::Robot {
            file: file.clone(),
            reason,
        })?;
        robot
    };
    robot.name = rules.name.clone();
    Ok(robot)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::locomotion::robot::builtin_robot;

    /// A TOML robot of the user's keeps its bodies and takes the environment's rules and name.
    #[test]
    fn a_toml_robot_takes_the_environments_rules() {
        let hopper = builtin_robot("hopper").unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("mine.toml");
        let text = include_str!("../../../assets/robots/hopper.toml")
            .replacen("name = \"hopper\"", "name = \"mine\"", 1)
            .replacen("power = 0.75", "power = 2.0", 1)
            .replacen("radius = 0.04", "radius = 0.03", 1);
        std::fs::write(&path, text).unwrap();
        let mine = load_robot(&path, &hopper, MjcfOptions::default()).unwrap();
        assert_eq!((mine.name.as_str(), mine.power), ("hopper", hopper.power));
        assert_eq!(mine.bodies[2].capsules[0].radius, 0.03);
        let refused = load_robot(
            &dir.path().join("none.xml"),
            &hopper,
            MjcfOptions::default(),
        )
        .unwrap_err();
        assert!(refused.to_string().contains("none.xml"), "{refused}");
        let pybullet = MjcfOptions {
            reading: crate::config::MjcfReading::Pybullet,
            ..MjcfOptions::default()
        };
        let refused = load_robot(&path, &hopper, pybullet).unwrap_err();
        assert!(refused.to_string().contains("TOML robot"), "{refused}");
    }
}
