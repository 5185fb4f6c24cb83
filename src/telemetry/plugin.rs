//! [`TelemetryPlugin`]: the Telemetry stage, and nothing else but wiring.

use bevy::prelude::*;

use crate::schedule::Telemetry as TelemetrySet;
use crate::telemetry::log::{Telemetry, log_step};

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
