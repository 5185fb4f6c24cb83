//! Environments as plugins: [`plugin::EnvironmentPlugin`] runs any
//! [`Environment`](crate::env::Environment) ([`systems`]), [`factory::EnvFactory`] hands one to
//! the drivers, and the built-in CartPole and Roboschool-style locomotion robots are written
//! against the same contract.

pub mod cartpole;
pub mod factory;
pub mod locomotion;
pub mod plugin;
pub mod systems;
