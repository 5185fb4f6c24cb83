//! [`TelemetryPlugin`]: the Telemetry stage, and nothing else but wiring.

use bevy::prelude::*;

use crate::schedule::{RecordSet, Stage, Telemetry as TelemetrySet};
use crate::telemetry::log::{Telemetry, log_step};
use crate::telemetry::trace::{StepTrace, capture_steps, write_steps};

/// The Telemetry stage's system, added only when a stream is open: a disabled stream costs
/// nothing.
#[derive(Clone)]
pub struct TelemetryPlugin {
    /// The stream and what it logs.
    pub telemetry: Telemetry,
}

impl Plugin for TelemetryPlugin {
    fn build(&self, app: &mut App) {
        app.insert_resource(self.telemetry.clone())
            .add_systems(Last, log_step.in_set(TelemetrySet));
    }
}

/// Writes the [`StepTrace`] resource that the driver inserts: every step's observation and
/// action (captured in Actuate) with its reward and end (written in Record, before the episode
/// is closed). Take the trace back with `remove_resource::<StepTrace>()` once the App has run,
/// and [`StepTrace::finish`] it.
pub struct StepTracePlugin;

impl Plugin for StepTracePlugin {
    fn build(&self, app: &mut App) {
        let traced = resource_exists::<StepTrace>;
        app.add_systems(Update, capture_steps.in_set(Stage::Actuate).run_if(traced))
            .add_systems(
                Update,
                write_steps.in_set(RecordSet::Transitions).run_if(traced),
            );
    }
}
