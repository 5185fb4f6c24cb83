//! The systems of the generic pipeline and of the PPO agent, one module per job.

pub mod act;
pub mod coach;
pub mod episodes;
pub mod judge;
pub mod learn;
pub mod record;
