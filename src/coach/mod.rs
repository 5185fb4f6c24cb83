//! CoachNet: the failure predictor trained beside the agent, with no Bevy in it.
//!
//! [`predictor::Coach`] owns both predictors (WSP and MLP, see [`model`]), their optimisers,
//! the episode store ([`dataset`]) and the state normaliser; [`metrics`] measures how well a
//! predictor ranks and calibrates, and how much of a failure the scenario decides at all.

pub mod dataset;
pub mod metrics;
pub mod model;
pub mod predictor;
