//! CoachNet: the failure predictor trained beside the agent, with no Bevy in it.
//!
//! [`predictor::Coach`] owns both predictors (WSP and MLP, see [`model`]), their optimisers,
//! the episode store ([`dataset`]) and the state normaliser; [`metrics`] measures how well a
//! predictor ranks and calibrates, [`predictability`] how much of a failure the scenario decides
//! at all, and [`baseline`] is the linear reader of the prefix that CoachNet is measured against.

pub mod baseline;
pub mod dataset;
pub mod metrics;
pub mod model;
pub mod predictability;
pub mod predictor;
