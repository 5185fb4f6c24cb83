//! [`Coach`]: both failure predictors, their optimisers, the episode store and the state
//! normaliser.
//!
//! [`Coach`] owns both predictors (WSP and MLP, see [`crate::coach::model`]), their optimisers, the dataset
//! ([`crate::coach::dataset`]) and the state normaliser. Stage 1 fills the dataset once the agent reaches the
//! configured return and trains both predictors; stage 2 (adversarial sampling) scores every
//! episode's prefix with the configured predictor and fine-tunes it every `M` environment steps
//! on all the data, recency-weighted.
//!
//! phi is the agent's age: its environment steps of training (stage 1 and stage 2 together)
//! divided by `coach.phi_scale`, so phi runs from 0 towards 1 over a run of that many steps.

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor, TensorData};
use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use serde::{Deserialize, Serialize};

use crate::coach::dataset::{CoachDataset, EpisodeRecord, SamplingSettings};
use crate::coach::metrics::ScoredEpisodes;
use crate::coach::model::{CoachDims, CoachModel, coach_loss, sigmoid};
use crate::config::{CoachConfig, CoachKind};
use crate::error::{Error, Result};
use crate::rl::normalize::RunningMeanStd;
use crate::rl::policy::to_vec1;
use crate::seed::splitmix64;

/// One network of a predictor, with its optimiser.
pub struct Member {
    /// The model on the autodiff device.
    pub model: CoachModel,
    /// Snapshot for scoring (no autodiff graph).
    pub scoring: CoachModel,
    /// Adam.
    pub optimizer: ModuleOptimizer,
}

impl Member {
    fn new(model: CoachModel) -> Self {
        let scoring = model.valid();
        Member {
            model,
            scoring,
            optimizer: AdamConfig::new().with_epsilon(1e-8).init(),
        }
    }
}

/// One predictor (WSP or MLP): `coach.ensemble` networks whose p(fail) is averaged.
pub struct Predictor {
    /// The networks, at least one.
    pub members: Vec<Member>,
    /// Minibatch steps taken (by each member).
    pub steps: u64,
}

/// Mean losses of a training pass.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct CoachTrainStats {
    /// `k1 * mse + k2 * bce`.
    pub loss: f32,
    /// State-prediction MSE (WSP only).
    pub mse: f32,
    /// Classification BCE.
    pub bce: f32,
    /// Minibatch steps.
    pub steps: usize,
}

/// CoachNet's state: predictors, data, normaliser, random generator.
pub struct Coach {
    /// Settings.
    pub config: CoachConfig,
    /// Sizes.
    pub dims: CoachDims,
    /// CoachNet-WSP.
    pub wsp: Predictor,
    /// CoachNet-MLP.
    pub mlp: Predictor,
    /// The episode store.
    pub dataset: CoachDataset,
    /// Statistics of the recorded states (non-padded steps only).
    pub state_stats: RunningMeanStd,
    /// Batch sampling.
    pub rng: Xoshiro256PlusPlus,
    /// The autodiff device.
    pub device: Device,
    /// The plain device scoring runs on.
    pub scoring_device: Device,
}

impl Coach {
    /// Fresh predictors and an empty dataset for states of `state_dim` values.
    pub fn new(
        config: &CoachConfig,
        state_dim: usize,
        prefix_len: usize,
        seed: u64,
    ) -> Result<Self> {
        if prefix_len == 0 || prefix_len >= config.horizon {
            return Err(Error::OutOfRange {
                key: "sampler.prefix_len".into(),
                value: prefix_len.to_string(),
                allowed: format!("1..{} (below coach.horizon)", config.horizon),
            });
        }
        let dims = CoachDims {
            state_dim,
            prefix_len,
            horizon: config.horizon,
            stride: config.predict_stride,
        };
        let device = Device::flex().autodiff();
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(splitmix64(seed ^ 0xc0ac));
        // Member by member, WSP then MLP, so that the first members are drawn as the single
        // networks of `ensemble = 1` are.
        let (mut wsp, mut mlp) = (Vec::new(), Vec::new());
        for _ in 0..config.ensemble.max(1) {
            wsp.push(Member::new(CoachModel::new(
                CoachKind::Wsp,
                dims,
                &config.wsp_lstm,
                &config.wsp_classifier,
                &mut rng,
                &device,
            )));
            mlp.push(Member::new(CoachModel::new(
                CoachKind::Mlp,
                dims,
                &[],
                &config.mlp_hidden,
                &mut rng,
                &device,
            )));
        }
        Ok(Coach {
            config: config.clone(),
            dims,
            wsp: Predictor {
                members: wsp,
                steps: 0,
            },
            mlp: Predictor {
                members: mlp,
                steps: 0,
            },
            dataset: CoachDataset::new(config.capacity, config.horizon, state_dim),
            state_stats: RunningMeanStd::new(state_dim),
            rng,
            device,
            scoring_device: Device::flex(),
        })
    }

    /// The predictor of `kind`.
    pub fn predictor(&self, kind: CoachKind) -> &Predictor {
        match kind {
            CoachKind::Wsp => &self.wsp,
            CoachKind::Mlp => &self.mlp,
        }
    }

    fn predictor_mut(&mut self, kind: CoachKind) -> &mut Predictor {
        match kind {
            CoachKind::Wsp => &mut self.wsp,
            CoachKind::Mlp => &mut self.mlp,
        }
    }

    /// Stores a finished episode and updates the state statistics with its recorded steps.
    pub fn add_record(&mut self, record: EpisodeRecord) {
        let s = self.dims.state_dim;
        self.state_stats
            .update(&record.states[..record.length * s], record.length);
        self.dataset.push(record);
    }

    /// Normalised copy of `states` (`steps` rows); rows at and beyond `valid` stay exactly zero.
    fn normalize_rows(&self, states: &[f32], steps: usize, valid: usize) -> Vec<f32> {
        let s = self.dims.state_dim;
        let mut out = vec![0.0f32; steps * s];
        let rows = valid.min(steps);
        out[..rows * s].copy_from_slice(&states[..rows * s]);
        self.state_stats.normalize(&mut out[..rows * s], 10.0);
        out
    }

    /// p(fail) for each prefix: `states` are `[l * S]` raw states, `phi` `[l]`. The mean over
    /// the predictor's members.
    pub fn predict(&self, kind: CoachKind, prefixes: &[(&[f32], &[f32])]) -> Vec<f32> {
        let per_member = self.member_predictions(kind, prefixes);
        let n = per_member.len() as f32;
        let mut mean = vec![0.0f32; prefixes.len()];
        for member in per_member {
            for (sum, p) in mean.iter_mut().zip(member) {
                *sum += p;
            }
        }
        mean.iter_mut().for_each(|p| *p /= n);
        mean
    }

    /// Each member's p(fail) for each prefix, `[members][prefixes]`.
    pub fn member_predictions(
        &self,
        kind: CoachKind,
        prefixes: &[(&[f32], &[f32])],
    ) -> Vec<Vec<f32>> {
        let members = &self.predictor(kind).members;
        if prefixes.is_empty() {
            return vec![Vec::new(); members.len()];
        }
        let (l, s) = (self.dims.prefix_len, self.dims.state_dim);
        let mut states = Vec::with_capacity(prefixes.len() * l * s);
        let mut phi = Vec::with_capacity(prefixes.len() * l);
        for (st, ph) in prefixes {
            states.extend(self.normalize_rows(st, l, l));
            phi.extend_from_slice(&ph[..l]);
        }
        let b = prefixes.len();
        let d = &self.scoring_device;
        let states = Tensor::from_data(TensorData::new(states, [b, l, s]), d);
        let phi = Tensor::from_data(TensorData::new(phi, [b, l]), d);
        members
            .iter()
            .map(|member| {
                let out = member.scoring.forward(states.clone(), phi.clone());
                to_vec1(sigmoid(out.logits))
            })
            .collect()
    }

    /// p(fail) for any number of prefixes, scored 256 at a time so that the scoring tensors stay
    /// small however many there are.
    pub fn predict_all(&self, kind: CoachKind, prefixes: &[(&[f32], &[f32])]) -> Vec<f32> {
        prefixes
            .chunks(256)
            .flat_map(|chunk| self.predict(kind, chunk))
            .collect()
    }

    /// p(fail) for stored-format records (their prefixes).
    pub fn predict_records(&self, kind: CoachKind, records: &[EpisodeRecord]) -> Vec<f32> {
        let (l, s) = (self.dims.prefix_len, self.dims.state_dim);
        let prefixes: Vec<(&[f32], &[f32])> = records
            .iter()
            .map(|r| (&r.states[..l * s], &r.phi[..l]))
            .collect();
        self.predict_all(kind, &prefixes)
    }

    /// Both predictors' p(fail) on `records`, with their labels: the input of Table 1.
    pub fn score(&self, records: &[EpisodeRecord]) -> ScoredEpisodes {
        ScoredEpisodes {
            wsp: self.predict_records(CoachKind::Wsp, records),
            mlp: self.predict_records(CoachKind::Mlp, records),
            labels: records.iter().map(|r| r.failed).collect(),
        }
    }

    /// `steps` minibatch steps of `kind` on recency-weighted, failure-balanced batches, for each
    /// member in turn at every step, each on a batch of its own. The losses are the means over
    /// members and steps.
    pub fn train(&mut self, kind: CoachKind, steps: usize) -> Result<CoachTrainStats> {
        let mut stats = CoachTrainStats::default();
        if self.dataset.is_empty() || steps == 0 {
            return Ok(stats);
        }
        let members = self.predictor(kind).members.len();
        let predicted_steps = self.dims.predicted_steps();
        let settings = SamplingSettings {
            recency_half_life: self.config.recency_half_life,
            min_failure_share: self.config.min_failure_share,
            max_failure_share: self.config.max_failure_share,
            age_bins: self.config.age_bins,
        };
        for _ in 0..steps {
            for member in 0..members {
                let (loss, mse, bce) =
                    self.minibatch_step(kind, member, &settings, &predicted_steps)?;
                stats.loss += loss;
                stats.mse += mse;
                stats.bce += bce;
            }
            self.predictor_mut(kind).steps += 1;
            stats.steps += 1;
        }
        for member in &mut self.predictor_mut(kind).members {
            member.scoring = member.model.valid();
        }
        let k = (stats.steps * members).max(1) as f32;
        stats.loss /= k;
        stats.mse /= k;
        stats.bce /= k;
        Ok(stats)
    }

    /// One Adam step of `kind`'s `member` on a batch freshly drawn under `settings`, WSP's
    /// targets at `predicted_steps`: its `(loss, mse, bce)`.
    fn minibatch_step(
        &mut self,
        kind: CoachKind,
        member: usize,
        settings: &SamplingSettings,
        predicted_steps: &[usize],
    ) -> Result<(f32, f32, f32)> {
        let (l, s, h) = (self.dims.prefix_len, self.dims.state_dim, self.dims.horizon);
        let p = predicted_steps.len();
        let indices = self
            .dataset
            .sample(self.config.batch_size, settings, &mut self.rng);
        let b = indices.len();
        let mut prefix = Vec::with_capacity(b * l * s);
        let mut phi = Vec::with_capacity(b * l);
        let mut target = Vec::with_capacity(b * p * s);
        let mut labels = Vec::with_capacity(b);
        for &i in &indices {
            let r = &self.dataset.records[i];
            let normalized = self.normalize_rows(&r.states, h, r.length);
            prefix.extend_from_slice(&normalized[..l * s]);
            for &t in predicted_steps {
                target.extend_from_slice(&normalized[t * s..(t + 1) * s]);
            }
            phi.extend_from_slice(&r.phi[..l]);
            labels.push(if r.failed { 1.0 } else { 0.0 });
        }
        let d = self.device.clone();
        let (k1, k2, lr) = (self.config.k1, self.config.k2, self.config.learning_rate);
        let member = &mut self.predictor_mut(kind).members[member];
        let output = member.model.forward(
            Tensor::from_data(TensorData::new(prefix, [b, l, s]), &d),
            Tensor::from_data(TensorData::new(phi, [b, l]), &d),
        );
        let targets = (kind == CoachKind::Wsp)
            .then(|| Tensor::from_data(TensorData::new(target, [b, p, s]), &d));
        let labels = Tensor::from_data(TensorData::new(labels, [b]), &d);
        let (loss, mse, bce) = coach_loss(output, targets, labels, k1, k2);
        let value: f32 = loss.clone().into_scalar();
        if !value.is_finite() {
            return Err(Error::NonFinite(format!("CoachNet-{} loss", kind.name())));
        }
        let grads = GradientsParams::from_grads(loss.backward(), &member.model);
        member.model = member.optimizer.step(lr, member.model.clone(), grads);
        Ok((value, mse.into_scalar::<f32>(), bce.into_scalar::<f32>()))
    }

    /// The BCE of `kind` on `records`, without training (for tests and reports).
    pub fn bce_on(&self, kind: CoachKind, records: &[EpisodeRecord]) -> f32 {
        let p = self.predict_records(kind, records);
        let n = p.len().max(1) as f32;
        p.iter()
            .zip(records)
            .map(|(p, r)| {
                let p = p.clamp(1e-6, 1.0 - 1e-6);
                if r.failed { -p.ln() } else { -(1.0 - p).ln() }
            })
            .sum::<f32>()
            / n
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::coach::dataset::EpisodeRecorder;
    use rand::RngExt;

    /// Episodes of a 3-D state `s_{t+1} = 0.9 s_t + (0.05, 0, 0)` from a random start; the label
    /// depends on the prefix: the episode fails (terminates at step 8 of H = 12) when
    /// `s_0[0] + s_0[1] > 0`.
    fn synthetic(n: usize, rng: &mut Xoshiro256PlusPlus) -> Vec<EpisodeRecord> {
        (0..n)
            .map(|_| {
                let mut s: Vec<f32> = (0..3).map(|_| rng.random_range(-1.0..=1.0)).collect();
                let failed = s[0] + s[1] > 0.0;
                let steps = if failed { 8 } else { 12 };
                let mut recorder = EpisodeRecorder::default();
                for _ in 0..steps {
                    recorder.push(&s, 0.3, 12);
                    s = vec![0.9 * s[0] + 0.05, 0.9 * s[1], 0.9 * s[2]];
                }
                recorder.finish(failed, steps, 12, 3)
            })
            .collect()
    }

    fn small_coach() -> Coach {
        let mut config = crate::config::Config::default().coach;
        config.horizon = 12;
        config.predict_stride = 2;
        config.wsp_lstm = vec![16, 16];
        config.wsp_classifier = vec![32];
        config.mlp_hidden = vec![32, 16];
        config.learning_rate = 3e-3;
        config.batch_size = 64;
        config.recency_half_life = 1e9;
        Coach::new(&config, 3, 4, 5).unwrap()
    }

    #[test]
    fn both_predictors_learn_a_label_that_depends_on_the_prefix() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
        let mut coach = small_coach();
        for record in synthetic(600, &mut rng) {
            coach.add_record(record);
        }
        let held_out = synthetic(200, &mut rng);
        for kind in [CoachKind::Mlp, CoachKind::Wsp] {
            let before = coach.bce_on(kind, &held_out);
            let first = coach.train(kind, 20).unwrap();
            coach.train(kind, 260).unwrap();
            let last = coach.train(kind, 20).unwrap();
            let after = coach.bce_on(kind, &held_out);
            assert!(
                after < 0.5 * before && after < 0.35,
                "{}: held-out BCE {before} -> {after}",
                kind.name()
            );
            if kind == CoachKind::Wsp {
                assert!(
                    last.mse < 0.5 * first.mse,
                    "state-prediction MSE {} -> {}",
                    first.mse,
                    last.mse
                );
            }
            let p = coach.predict_records(kind, &held_out);
            let accuracy = p
                .iter()
                .zip(&held_out)
                .filter(|(p, r)| (**p > 0.5) == r.failed)
                .count() as f32
                / held_out.len() as f32;
            assert!(accuracy > 0.85, "{}: accuracy {accuracy}", kind.name());
        }
    }

    /// p(fail) of an ensemble is the plain mean of its members' (hand-computed here from each
    /// member's own output), its members start apart, and its first member starts as the single
    /// network of the same seed, so `ensemble = 1` draws what it drew before the key existed.
    #[test]
    fn an_ensemble_scores_the_mean_of_its_independent_members() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(4);
        let records = synthetic(40, &mut rng);
        let (l, s) = (4, 3);
        let prefixes: Vec<(&[f32], &[f32])> = records
            .iter()
            .map(|r| (&r.states[..l * s], &r.phi[..l]))
            .collect();
        let single = small_coach();
        let mut config = single.config.clone();
        config.ensemble = 3;
        let mut ensemble = Coach::new(&config, 3, 4, 5).unwrap();
        for record in &records {
            ensemble.add_record(record.clone());
        }
        let mut single = single;
        for record in &records {
            single.add_record(record.clone());
        }
        for kind in [CoachKind::Wsp, CoachKind::Mlp] {
            let members = ensemble.member_predictions(kind, &prefixes);
            assert_eq!(members.len(), 3);
            assert_eq!(members[0], single.predict(kind, &prefixes), "{kind:?}");
            assert_ne!(members[0], members[1], "{kind:?}");
            let mean = ensemble.predict(kind, &prefixes);
            for (i, p) in mean.iter().enumerate() {
                let hand = (members[0][i] + members[1][i] + members[2][i]) / 3.0;
                assert!((p - hand).abs() < 1e-7, "{kind:?} {i}: {p} against {hand}");
            }
        }
        let stats = ensemble.train(CoachKind::Mlp, 3).unwrap();
        assert_eq!((stats.steps, ensemble.mlp.steps), (3, 3));
        let trained = ensemble.member_predictions(CoachKind::Mlp, &prefixes);
        assert_ne!(trained[1], trained[2]);
    }

    #[test]
    fn training_is_reproducible() {
        let make = || {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
            let mut coach = small_coach();
            for record in synthetic(100, &mut rng) {
                coach.add_record(record);
            }
            let stats = coach.train(CoachKind::Wsp, 5).unwrap();
            (
                stats,
                coach.predict_records(CoachKind::Wsp, &synthetic(10, &mut rng)),
            )
        };
        assert_eq!(make(), make());
    }
}
