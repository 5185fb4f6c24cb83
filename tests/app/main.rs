//! Whole-App behaviour: stage order and ambiguities, episode flow, physics against analytic
//! equations, training end to end, determinism, checkpoints and the command line.

mod adversarial;
mod cartpole_physics;
mod cli;
mod coach_tools;
mod contacts;
mod experiment;
mod headroom;
mod hostile;
mod jobs;
mod labels;
mod locomotion;
mod open_loop;
mod pipeline;
mod robot_files;
mod scenario;
mod support;
mod telemetry;
mod training;
mod writers;
