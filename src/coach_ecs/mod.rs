//! CoachNet in the ECS pipeline: its state ([`state`]), its systems ([`systems`]) and the
//! plugin that wires them into the stages ([`plugin`]).

pub mod plugin;
pub mod resume;
pub mod state;
pub mod systems;
