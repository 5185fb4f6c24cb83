//! Roboschool-style locomotion: Hopper, Walker2D and HalfCheetah (planar) and the Ant (free in
//! space) from their robot descriptions, as [`Environment`](crate::env::Environment)s.
//!
//! Each robot is a rapier multibody: for a planar robot, a fixed anchor per instance and a
//! planar root joint (slide x, slide z, hinge y; linear y and angular x, z locked) to the
//! torso; for a free one, the torso as the multibody's floating root. Limited hinges run down
//! the limb chains. Robot bodies collide only with the ground.
//!
//! Control dt is 0.0165 s with 4 substeps, and episodes are truncated at 1000 steps. Torque is
//! `power * gear * clip(a, -1, 1)`, applied as equal and opposite torques about the hinge axis on
//! child and parent for every substep of the control step.
//!
//! Observation (clipped to +/- 5), as Roboschool's `calc_state`:
//! `[z - z0, sin(angle to target), cos(angle to target), 0.3 vx, 0.3 vy, 0.3 vz, roll, pitch]`,
//! then per actuated joint `(position scaled to [-1, 1] over its range, 0.1 * joint speed)`,
//! then the 0/1 ground-contact flags of the feet. The walk target is 1 km ahead along +x; motion
//! is planar, so `vy` and `roll` are 0 (a free robot's are its own, with the velocity turned
//! into the frame of its yaw, as Roboschool does). This observation is also the state CoachNet reads: it
//! holds the whole planar state of the robot (root height, pitch and velocities, every joint's
//! position and speed) plus the contacts, and nothing else that the dynamics depend on.
//!
//! Reward, as Roboschool's forward walkers: alive (+1, or -1 on the failing step) + progress
//! (decrease of the distance to the target per second, from the mean position of the bodies) -
//! 2 * mean|a * scaled joint speed| - 0.1 * mean(a^2) - 0.2 per joint at its limit (|scaled
//! position| > 0.99) - 1 per foot touching anything but the ground (never, here: robot bodies
//! do not collide with each other, as in the MuJoCo models).
//!
//! Failure (`terminated`): torso height at or below `termination.min_torso_z`, |pitch| at or
//! above `termination.max_abs_pitch`, or ground contact of a `contacts.fail_on_ground` body.
//!
//! Reset: the root at its nominal pose with zero velocity, every actuated joint at a seeded
//! uniform offset in +/- 0.1 rad (clipped to its range) with zero velocity, as Roboschool's
//! `robot_specific_reset`. A robot alone in its world (`physics.worlds = "separate"`) first gets
//! its world back as it was after its first step
//! ([`PristineWorld`](crate::env::pristine::PristineWorld)), so that no contact state survives
//! the reset and a scenario seed always gives the same episode for the same actions. In a shared
//! world the other robots keep running, so only the robot's own coordinates are reset.
//!
//! Scenario families ([`scenario`], `[scenario]` in the config, each off by default) vary more
//! than the joint offsets: terrain blocks along the path with a forward height scan appended to
//! the observation, pushes on the torso, a wider initial state with a torso velocity, and scales
//! of mass, friction and actuator strength (optionally observed). Each family draws from its own
//! stream of the scenario seed; with all of them off an episode is the paper's, bit for bit.
//!
//! [`model`] derives what the systems need from a [`robot`] description, [`measure`] holds the
//! observation, reward and failure rules as pure functions, and [`env`](mod@env) is the environment.

pub mod bodies;
pub mod env;
pub mod instance;
pub mod measure;
pub mod mjcf;
pub mod model;
pub mod robot;
pub mod robot_file;
pub mod scenario;
pub mod scenario_config;
pub mod shapes;
