//! The generic pipeline: instances and their episodes ([`episodes`]), the Judge stage
//! ([`judge`]), and the plugin that chains the stages ([`plugin`]).

pub mod episodes;
pub mod judge;
pub mod plugin;
