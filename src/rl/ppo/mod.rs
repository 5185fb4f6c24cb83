//! Proximal Policy Optimisation: the losses ([`loss`]) and the update ([`learner`]).

pub mod learner;
pub mod loss;
