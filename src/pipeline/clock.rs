//! Wall time per stage: a mark at every boundary between the stage sets of `Update`, so that a
//! run can say where its time went (physics, inference, learner updates, bookkeeping).

use bevy::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;

use crate::schedule::Stage;

/// Wall-clock seconds spent in each stage of the control step, summed over the App's control
/// steps. Stages that do not run in a step (during resimulation, say) add nothing.
#[derive(Resource, Debug, Clone, Default)]
pub struct StageClock {
    /// Seconds per stage, in [`Stage::ORDER`].
    seconds: [f64; Stage::ORDER.len()],
    /// The marks of the current control step: before each stage and after the last.
    marks: [Option<Instant>; Stage::ORDER.len() + 1],
}

impl StageClock {
    /// Seconds per stage so far, named.
    pub fn seconds(&self) -> StageSeconds {
        StageSeconds::from_array(self.seconds)
    }

    /// Continues from earlier totals (a resumed run's, so that its figures cover the whole run).
    pub fn continue_from(&mut self, earlier: StageSeconds) {
        self.seconds = earlier.to_array();
    }

    /// Starts counting from zero (after a warm-up, say).
    pub fn reset(&mut self) {
        *self = StageClock::default();
    }
}

/// Wall-clock seconds spent in each stage, as [`StageClock`] measured them.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StageSeconds {
    /// The policy choosing actions (inference).
    pub act: f64,
    /// Actions turned into forces.
    pub actuate: f64,
    /// bevy_rapier: sync, the substeps, writeback.
    pub physics: f64,
    /// Observations, rewards and terminations.
    pub observe: f64,
    /// Episode bookkeeping and CoachNet's prefix scoring.
    pub score: f64,
    /// Verdicts.
    pub judge: f64,
    /// Transitions into the rollout, finished episodes into the log.
    pub record: f64,
    /// New scenarios for ended and rejected episodes.
    pub reset: f64,
    /// PPO updates (and CoachNet's fine-tuning, where it runs in this stage).
    pub learn: f64,
}

impl StageSeconds {
    fn from_array(s: [f64; Stage::ORDER.len()]) -> Self {
        let [
            act,
            actuate,
            physics,
            observe,
            score,
            judge,
            record,
            reset,
            learn,
        ] = s;
        StageSeconds {
            act,
            actuate,
            physics,
            observe,
            score,
            judge,
            record,
            reset,
            learn,
        }
    }

    fn to_array(self) -> [f64; Stage::ORDER.len()] {
        self.named().map(|(_, s)| s)
    }

    /// Every stage, named, in pipeline order.
    pub fn named(&self) -> [(&'static str, f64); Stage::ORDER.len()] {
        [
            ("Act", self.act),
            ("Actuate", self.actuate),
            ("Physics", self.physics),
            ("Observe", self.observe),
            ("Score", self.score),
            ("Judge", self.judge),
            ("Record", self.record),
            ("Reset", self.reset),
            ("Learn", self.learn),
        ]
    }

    /// The sum over every stage.
    pub fn total(&self) -> f64 {
        self.named().iter().map(|(_, s)| s).sum()
    }

    /// The coarse split of a run's `wall_seconds`: the simulation (actuation, physics and
    /// observation), inference (Act), learner updates (Learn) and bookkeeping (everything else,
    /// the time between control steps included).
    pub fn breakdown(&self, wall_seconds: f64) -> TimeBreakdown {
        let simulation = self.actuate + self.physics + self.observe;
        TimeBreakdown {
            simulation,
            inference: self.act,
            update: self.learn,
            bookkeeping: (wall_seconds - simulation - self.act - self.learn).max(0.0),
        }
    }
}

/// Where a run's wall time went, in seconds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct TimeBreakdown {
    /// Actuation, the physics substeps and observation.
    pub simulation: f64,
    /// The policy choosing actions.
    pub inference: f64,
    /// Learner updates.
    pub update: f64,
    /// Everything else: episode bookkeeping, verdicts, recording, resets, and the driver between
    /// control steps (metrics, progress).
    pub bookkeeping: f64,
}

/// A mark before stage `K` (`K = Stage::ORDER.len()`: after the last). The last mark adds the
/// step's intervals to the totals.
fn mark<const K: usize>(mut clock: ResMut<StageClock>) {
    let now = Instant::now();
    if K == 0 {
        clock.marks = Default::default();
    }
    clock.marks[K] = Some(now);
    if K == Stage::ORDER.len() {
        for i in 0..Stage::ORDER.len() {
            if let (Some(a), Some(b)) = (clock.marks[i], clock.marks[i + 1]) {
                clock.seconds[i] += (b - a).as_secs_f64();
            }
        }
    }
}

/// Adds the [`StageClock`] and its marks to `Update`.
pub fn add_stage_clock(app: &mut App) {
    app.init_resource::<StageClock>();
    let s = Stage::ORDER;
    app.add_systems(Update, mark::<0>.before(s[0]));
    app.add_systems(Update, mark::<1>.after(s[0]).before(s[1]));
    app.add_systems(Update, mark::<2>.after(s[1]).before(s[2]));
    app.add_systems(Update, mark::<3>.after(s[2]).before(s[3]));
    app.add_systems(Update, mark::<4>.after(s[3]).before(s[4]));
    app.add_systems(Update, mark::<5>.after(s[4]).before(s[5]));
    app.add_systems(Update, mark::<6>.after(s[5]).before(s[6]));
    app.add_systems(Update, mark::<7>.after(s[6]).before(s[7]));
    app.add_systems(Update, mark::<8>.after(s[7]).before(s[8]));
    app.add_systems(Update, mark::<9>.after(s[8]));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_breakdown_groups_the_stages_and_leaves_the_rest_to_bookkeeping() {
        let s = StageSeconds {
            act: 1.0,
            actuate: 0.5,
            physics: 6.0,
            observe: 0.5,
            score: 0.25,
            judge: 0.25,
            record: 0.5,
            reset: 0.5,
            learn: 4.0,
        };
        assert_eq!(s.total(), 13.5);
        let b = s.breakdown(15.0);
        // 0.5 + 6 + 0.5 = 7 simulating; 15 - 7 - 1 - 4 = 3 for the rest.
        assert_eq!(
            b,
            TimeBreakdown {
                simulation: 7.0,
                inference: 1.0,
                update: 4.0,
                bookkeeping: 3.0
            }
        );
        assert_eq!(s.named()[2], ("Physics", 6.0));
    }

    #[test]
    fn the_clock_times_each_stage_of_each_control_step() {
        let mut app = App::new();
        Stage::configure_order(&mut app);
        add_stage_clock(&mut app);
        app.add_systems(
            Update,
            (|| std::thread::sleep(std::time::Duration::from_millis(20))).in_set(Stage::Physics),
        );
        for _ in 0..3 {
            app.update();
        }
        let s = app.world().resource::<StageClock>().seconds();
        assert!(s.physics >= 0.060, "{s:?}");
        assert!(s.learn < 0.010 && s.act < 0.010, "{s:?}");
        let mut clock = app.world_mut().resource_mut::<StageClock>();
        clock.reset();
        assert_eq!(clock.seconds().total(), 0.0);
        clock.continue_from(s);
        assert_eq!(clock.seconds(), s);
    }
}
