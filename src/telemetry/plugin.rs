//! [`TelemetryPlugin`]: the Telemetry stage, and nothing else but wiring.

use bevy::prelude::*;

use std::sync::{Arc, Mutex};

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

/// Writes a [`StepTrace`]: every step's observation and action (captured in Actuate) with its
/// reward and end (written in Record). Take the trace back from the App's
/// world with `remove_resource::<StepTrace>()` once it has run, and [`StepTrace::finish`] it.
#[derive(Clone)]
pub struct StepTracePlugin {
    trace: Arc<Mutex<Option<StepTrace>>>,
}

impl StepTracePlugin {
    /// A plugin that inserts `trace` into the App it is added to.
    pub fn new(trace: StepTrace) -> Self {
        StepTracePlugin {
            trace: Arc::new(Mutex::new(Some(trace))),
        }
    }
}

impl Plugin for StepTracePlugin {
    fn build(&self, app: &mut App) {
        if let Some(trace) = self.trace.lock().expect("trace lock").take() {
            app.insert_resource(trace);
        }
        app.add_systems(Update, capture_steps.in_set(Stage::Actuate))
            .add_systems(Update, write_steps.in_set(RecordSet::Transitions));
    }
}
