//! The PPO agent in the ECS pipeline: its state ([`state`]), one module per system ([`act`],
//! [`record`], [`learn`]) and the plugin that wires them into the stages ([`plugin`]).

pub mod act;
pub mod learn;
pub mod plugin;
pub mod record;
pub mod resume;
pub mod state;
