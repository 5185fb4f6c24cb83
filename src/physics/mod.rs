//! Physics: the instances' rapier worlds ([`worlds`]), stepping them as the Physics stage
//! ([`plugin`]).
//!
//! Instances are isolated in one of two ways, chosen by config (`physics.worlds`):
//! - `separate`: one rapier context per instance, each with its own ground. Contexts are
//!   independent, so the Physics stage steps them in parallel on `physics.threads` threads.
//! - `shared`: one context for all instances. Robots collide only with the ground (collision
//!   groups), so no contact crosses instances; rapier steps it on one thread.
//!
//! Either way each instance carries an [`InstanceWorld`](crate::env::InstanceWorld) naming its context; environments spawn
//! their bodies with `RapierContextEntityLink(world)`. The step itself is bevy_rapier's
//! `RapierContextSimulation::step_simulation` with a fixed timestep of `control_dt` in
//! `substeps` substeps, placed in bevy_rapier's `PhysicsSet::StepSimulation`.

pub mod plugin;
pub mod worlds;
