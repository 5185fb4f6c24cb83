//! PPO as plain maths over burn tensors, with no Bevy: the Gaussian actor-critic ([`policy`])
//! and its state-dependent exploration ([`gsde`]), observation and reward normalisation
//! ([`normalize`]), the time left in the episode as an input ([`time_feature`]), the rollout and
//! GAE ([`rollout`]), and the losses and the update ([`ppo`]).

pub mod gsde;
pub mod normalize;
pub mod policy;
pub mod ppo;
pub mod rollout;
pub mod time_feature;
