//! Range checks of every config value, each naming its key and the allowed range.

use crate::config::ranges::{float_range, int_range, out_of_range};
use crate::config::schema::{Arm, Config};
use crate::error::Result;
use crate::seed::MAX_EVAL_SEED;

impl Config {
    /// Checks every value against its allowed range, naming the key on failure.
    pub fn validate(&self) -> Result<()> {
        int_range("n_envs", self.n_envs as u64, 1, 4096)?;
        int_range("total_steps", self.total_steps, 1, 1_000_000_000_000)?;
        if self.env.name.trim().is_empty() {
            return Err(out_of_range(
                "env.name",
                "\"\"",
                "a registered environment name",
            ));
        }
        if let Some(limit) = self.env.max_episode_steps {
            int_range("env.max_episode_steps", u64::from(limit), 1, 10_000_000)?;
        }
        // Held over a control step (0.0165 s), the drag stays a small, stable share of a
        // link's momentum only while k (1 + |v|) is well under 1 / 0.0165 per second.
        if let Some(k) = self.env.link_damping {
            float_range("env.link_damping", f64::from(k), 0.0, 10.0)?;
        }
        if let Some(iterations) = self.physics.solver_iterations {
            int_range("physics.solver_iterations", iterations as u64, 1, 100)?;
        }
        if let Some(frequency) = self.physics.ground_contact_frequency {
            float_range_open_low(
                "physics.ground_contact_frequency",
                frequency as f64,
                0.0,
                10_000.0,
            )?;
        }
        if self.policy.hidden.is_empty() || self.policy.hidden.iter().any(|&w| w == 0 || w > 8192) {
            return Err(out_of_range(
                "policy.hidden",
                &format!("{:?}", self.policy.hidden),
                "one or more layer widths in 1..=8192",
            ));
        }
        float_range(
            "policy.init_log_std",
            self.policy.init_log_std as f64,
            -5.0,
            2.0,
        )?;
        let p = &self.ppo;
        int_range("ppo.n_steps", p.n_steps as u64, 1, 1_000_000)?;
        float_range_open_low("ppo.learning_rate", p.learning_rate, 0.0, 1.0)?;
        float_range("ppo.gamma", p.gamma as f64, 0.0, 1.0)?;
        float_range("ppo.gae_lambda", p.gae_lambda as f64, 0.0, 1.0)?;
        int_range("ppo.n_epochs", p.n_epochs as u64, 1, 1000)?;
        int_range(
            "ppo.n_minibatches",
            p.n_minibatches as u64,
            1,
            self.batch_size() as u64,
        )?;
        float_range("ppo.clip_coef", p.clip_coef as f64, 0.0, 1.0)?;
        float_range("ppo.ent_coef", p.ent_coef as f64, 0.0, 1.0)?;
        float_range("ppo.vf_coef", p.vf_coef as f64, 0.0, 100.0)?;
        float_range_open_low("ppo.max_grad_norm", p.max_grad_norm as f64, 0.0, 1e6)?;
        float_range("ppo.target_kl", p.target_kl as f64, 0.0, 10.0)?;
        float_range_open_low("ppo.observation_clip", p.observation_clip as f64, 0.0, 1e6)?;
        float_range_open_low("ppo.reward_clip", p.reward_clip as f64, 0.0, 1e6)?;
        float_range_open_low("ppo.adam_epsilon", p.adam_epsilon as f64, 0.0, 1.0)?;
        int_range("ppo.learner_threads", p.learner_threads as u64, 1, 2)?;
        int_range(
            "sampler.prefix_len",
            self.sampler.prefix_len as u64,
            1,
            10_000,
        )?;
        // A transition reaches the rollout only once its episode's prefix is judged, so at any
        // moment up to `prefix_len` steps of every instance wait for their verdict: a budget of
        // one rollout alone can end before the first update.
        let rollout = self.batch_size() as u64;
        let awaiting = self.n_envs as u64 * self.sampler.prefix_len as u64;
        let least = rollout + awaiting;
        for (key, steps) in [
            ("total_steps", self.total_steps),
            (
                "experiment.stage1_max_steps",
                self.experiment.stage1_max_steps,
            ),
            ("experiment.stage2_steps", self.experiment.stage2_steps),
        ] {
            if steps < least {
                return Err(out_of_range(
                    key,
                    &steps.to_string(),
                    &format!(
                        "at least one rollout and the prefixes awaiting their verdict, \
                         ppo.n_steps * n_envs + n_envs * sampler.prefix_len = {rollout} + \
                         {awaiting} = {least} steps, or no PPO update would run"
                    ),
                ));
            }
        }
        float_range("sampler.alpha", self.sampler.alpha as f64, 0.0, 100.0)?;
        float_range("sampler.hard_share", self.sampler.hard_share, 0.0, 1.0)?;
        float_range_open_low(
            "sampler.mu_ramp_share",
            self.sampler.mu_ramp_share,
            0.0,
            1.0,
        )?;
        float_range_open_low("sampler.mu0", self.sampler.mu0 as f64, 0.0, 1.0)?;
        let c = &self.coach;
        int_range("coach.horizon", c.horizon as u64, 2, 10_000)?;
        if self.sampler.prefix_len >= c.horizon {
            return Err(out_of_range(
                "sampler.prefix_len",
                &self.sampler.prefix_len.to_string(),
                &format!(
                    "allowed 1..{} (below coach.horizon = {})",
                    c.horizon, c.horizon
                ),
            ));
        }
        int_range(
            "coach.predict_stride",
            c.predict_stride as u64,
            1,
            c.horizon as u64,
        )?;
        int_range("coach.capacity", c.capacity as u64, 1, 10_000_000)?;
        int_range(
            "coach.stage1_episodes",
            c.stage1_episodes as u64,
            0,
            10_000_000,
        )?;
        float_range_open_low("coach.phi_scale", c.phi_scale, 0.0, 1e15)?;
        for (key, widths) in [
            ("coach.wsp_lstm", &c.wsp_lstm),
            ("coach.wsp_classifier", &c.wsp_classifier),
            ("coach.mlp_hidden", &c.mlp_hidden),
        ] {
            if widths.is_empty() || widths.iter().any(|&w| w == 0 || w > 8192) {
                return Err(out_of_range(
                    key,
                    &format!("{widths:?}"),
                    "one or more widths in 1..=8192",
                ));
            }
        }
        float_range("coach.k1", c.k1 as f64, 0.0, 1e6)?;
        float_range("coach.k2", c.k2 as f64, 0.0, 1e6)?;
        float_range_open_low("coach.learning_rate", c.learning_rate, 0.0, 1.0)?;
        int_range("coach.batch_size", c.batch_size as u64, 1, 1_000_000)?;
        int_range("coach.finetune_every", c.finetune_every, 1, u64::MAX / 2)?;
        float_range_open_low("coach.recency_half_life", c.recency_half_life, 0.0, 1e12)?;
        float_range("coach.min_failure_share", c.min_failure_share, 0.0, 1.0)?;
        float_range(
            "coach.max_failure_share",
            c.max_failure_share,
            c.min_failure_share,
            1.0,
        )?;
        int_range("coach.age_bins", c.age_bins as u64, 1, 1_000)?;
        int_range("coach.ensemble", c.ensemble as u64, 1, 64)?;
        let e = &self.experiment;
        int_range(
            "experiment.stage1_max_steps",
            e.stage1_max_steps,
            1,
            1_000_000_000_000,
        )?;
        int_range(
            "experiment.stage2_steps",
            e.stage2_steps,
            1,
            1_000_000_000_000,
        )?;
        float_range_open_low(
            "experiment.stage2_learning_rate",
            e.stage2_learning_rate,
            0.0,
            1.0,
        )?;
        int_range(
            "experiment.checkpoint_every",
            e.checkpoint_every,
            1,
            1_000_000_000_000,
        )?;
        int_range(
            "experiment.eval_episodes",
            e.eval_episodes as u64,
            1,
            1_000_000,
        )?;
        int_range(
            "experiment.coach_eval_episodes",
            e.coach_eval_episodes as u64,
            2,
            1_000_000,
        )?;
        int_range(
            "experiment.final_window",
            e.final_window as u64,
            1,
            1_000_000,
        )?;
        self.validate_arms()?;
        let plr = &self.plr;
        float_range("plr.replay_prob", plr.replay_prob, 0.0, 1.0)?;
        float_range("plr.rho", plr.rho, 0.0, 1.0)?;
        int_range("plr.buffer_size", plr.buffer_size as u64, 1, 10_000_000)?;
        float_range_open_low("plr.temperature", plr.temperature, 0.0, 1e6)?;
        float_range("plr.staleness_coef", plr.staleness_coef, 0.0, 1.0)?;
        self.slurm.validate()?;
        int_range("eval.episodes", self.eval.episodes as u64, 1, 1_000_000)?;
        int_range("eval.seed_start", self.eval.seed_start, 0, MAX_EVAL_SEED)?;
        int_range("eval.n_envs", self.eval.n_envs as u64, 1, 4096)?;
        int_range("physics.threads", self.physics.threads as u64, 1, 64)?;
        Ok(())
    }
}
impl Config {
    /// The arms: at least VMC (every comparison is with it), each once, and ADV wherever an arm
    /// follows ADV's acceptance rate.
    fn validate_arms(&self) -> Result<()> {
        let arms = &self.experiment.arms;
        let listed = arms
            .iter()
            .map(|a| format!("\"{}\"", a.name()))
            .collect::<Vec<_>>()
            .join(", ");
        if !arms.contains(&Arm::Vmc) {
            return Err(out_of_range(
                "experiment.arms",
                &format!("[{listed}]"),
                "a list that holds \"vmc\": every other arm is compared with it",
            ));
        }
        for (i, arm) in arms.iter().enumerate() {
            if arms[..i].contains(arm) {
                return Err(out_of_range(
                    "experiment.arms",
                    &format!("[{listed}]"),
                    &format!("each arm once (\"{}\" is listed twice)", arm.name()),
                ));
            }
            if arm.follows_adv() && !arms.contains(&Arm::Adv) {
                return Err(out_of_range(
                    "experiment.arms",
                    &format!("[{listed}]"),
                    &format!(
                        "\"adv\" listed too: \"{}\" accepts at ADV's rate, read from ADV's run",
                        arm.name()
                    ),
                ));
            }
        }
        Ok(())
    }
}

fn float_range_open_low(key: &str, value: f64, lo: f64, hi: f64) -> Result<()> {
    if !value.is_finite() || value <= lo || value > hi {
        return Err(out_of_range(
            key,
            &value.to_string(),
            &format!("allowed ({lo}, {hi}]"),
        ));
    }
    Ok(())
}
