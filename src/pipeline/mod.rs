//! The generic pipeline: instances and their episodes ([`episodes`]), the Judge stage
//! ([`judge`]), the wall time per stage ([`clock`]), and the plugin that chains the stages
//! ([`plugin`]).

pub mod clock;
pub mod episodes;
pub mod judge;
pub mod plugin;
pub mod resume;
