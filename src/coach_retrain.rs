//! `coachnet coach-train`: CoachNet trained again from scratch on the episode store of a
//! checkpoint, under other CoachNet settings, beside the same agent. Predictor ablations
//! (sizes, learning rate, minibatch steps, loss weights, batch sampling) then cost a CoachNet
//! training, not a stage 1: score the result with `coach-eval --coach`.
//!
//! With the checkpoint's own settings and its training seed this reproduces stage 1's
//! CoachNet, as long as its store never dropped an episode for room: stage 1 builds it fresh
//! from that seed, stores every episode in order, and trains each predictor once at the end,
//! which is what [`retrain_coach`] does.

use crate::checkpoint::Checkpoint;
use crate::coach::predictor::Coach;
use crate::config::{CoachConfig, CoachKind};
use crate::error::{Error, Result};

/// A fresh CoachNet under `config`, seeded with `seed`, given every episode of `checkpoint`'s
/// store (oldest first) and trained for `config.train_steps` minibatch steps per predictor,
/// WSP then MLP. Settings that the stored episodes were recorded under (`horizon`,
/// `phi_scale`) must stay as they were; the checkpoint must hold its episode store (a run's
/// final checkpoint does, periodic ones do not).
pub fn retrain_coach(checkpoint: &Checkpoint, config: &CoachConfig, seed: u64) -> Result<Coach> {
    let stored = checkpoint.to_coach(seed)?;
    if stored.dataset.is_empty() {
        return Err(Error::checkpoint(
            &checkpoint.dir,
            "holds no CoachNet episodes (periodic checkpoints keep no episode store): use the \
             run's final checkpoint, the run directory itself",
        ));
    }
    for (key, was, now) in [
        (
            "horizon",
            stored.config.horizon as f64,
            config.horizon as f64,
        ),
        ("phi_scale", stored.config.phi_scale, config.phi_scale),
    ] {
        if was != now {
            return Err(Error::InvalidConfig(format!(
                "coach.{key} = {now}: the stored episodes were recorded with coach.{key} = \
                 {was}, and it cannot change without recording them again"
            )));
        }
    }
    let mut coach = Coach::new(config, stored.dims.state_dim, stored.dims.prefix_len, seed)?;
    for record in stored.dataset.records {
        coach.add_record(record);
    }
    for kind in [CoachKind::Wsp, CoachKind::Mlp] {
        coach.train(kind, config.train_steps)?;
    }
    Ok(coach)
}
