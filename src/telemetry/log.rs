//! The Telemetry stage system (bodies, verdicts, outcomes), and the driver's time series.

use bevy::prelude::*;
use bevy_rapier3d::plugin::context::{RapierContextEntityLink, RapierRigidBodySet};
use bevy_rapier3d::prelude::RapierRigidBodyHandle;
use rerun::RecordingStream;
use std::collections::HashMap;

use crate::coach::metrics::CoachEvalReport;
use crate::config::TelemetryConfig;
use crate::env::{BodyShape, EnvInstance, ResetRequest, ScenarioMarks, Visual};
use crate::episode::{Episode, EpisodeEnd, EpisodeLog, EpisodeVerdict, StepCounters, is_running};

/// The open stream and what telemetry remembers between steps.
#[derive(Resource, Clone)]
pub struct Telemetry {
    /// The stream.
    pub rec: RecordingStream,
    /// Throttling.
    pub config: TelemetryConfig,
    /// Prefix length, for verdict paths.
    pub prefix_len: usize,
    /// Verdicts logged so far.
    pub verdicts_logged: u64,
    /// Entity-path prefix of this run (`""` for a lone run, `seed-1/adv/` in an experiment).
    pub root: String,
    /// Added to the run's env steps on the `env_step` timeline: the agent's age when the run
    /// started, so that stage 2 continues stage 1's timeline.
    pub step_offset: u64,
    shapes_logged: HashMap<usize, bool>,
    paths: HashMap<usize, Vec<[f32; 3]>>,
    prefixes: HashMap<usize, Vec<[f32; 3]>>,
    ground_logged: bool,
    finished_logged: usize,
    pushes_shown: std::collections::HashSet<usize>,
}

impl Telemetry {
    /// Telemetry on `rec`.
    pub fn new(
        rec: RecordingStream,
        config: TelemetryConfig,
        prefix_len: usize,
        root: &str,
        step_offset: u64,
    ) -> Self {
        Telemetry {
            rec,
            config,
            prefix_len,
            verdicts_logged: 0,
            root: root.to_string(),
            step_offset,
            shapes_logged: HashMap::new(),
            paths: HashMap::new(),
            prefixes: HashMap::new(),
            ground_logged: false,
            finished_logged: 0,
            pushes_shown: std::collections::HashSet::new(),
        }
    }
}

/// Colour of accepted (green) and rejected (red) episodes' prefixes and scores.
fn verdict_color(accepted: bool) -> rerun::Color {
    if accepted {
        rerun::Color::from_rgb(40, 170, 60)
    } else {
        rerun::Color::from_rgb(210, 40, 40)
    }
}

/// The display offset of an instance.
fn offset(index: usize) -> Vec3 {
    Vec3::new(0.0, LANE_WIDTH * index as f32, 0.0)
}

/// Metres between instances' lanes (along y): wider than every robot, narrow enough that a
/// few dozen lanes fit in one view.
const LANE_WIDTH: f32 = 0.6;

fn to_rr(v: Vec3) -> [f32; 3] {
    [v.x, v.y, v.z]
}

/// A body's pose read from rapier (the Bevy transform lags a step behind a reset).
fn pose(
    entity: Entity,
    handles: &Query<(&RapierRigidBodyHandle, &RapierContextEntityLink)>,
    worlds: &Query<&RapierRigidBodySet>,
) -> Option<(Vec3, Quat)> {
    let (handle, link) = handles.get(entity).ok()?;
    let body = worlds.get(link.0).ok()?.bodies.get(handle.0)?;
    Some((body.translation(), *body.rotation()))
}

/// Telemetry stage: verdicts, outcomes, prefix paths of every instance and the bodies of the
/// tracked ones.
#[allow(clippy::type_complexity, clippy::too_many_arguments)]
pub fn log_step(
    mut telemetry: ResMut<Telemetry>,
    counters: Res<StepCounters>,
    log: Res<EpisodeLog>,
    mut verdicts: MessageReader<EpisodeVerdict>,
    instances: Query<(
        &EnvInstance,
        &Episode,
        &ResetRequest,
        Option<&Visual>,
        Option<&ScenarioMarks>,
    )>,
    handles: Query<(&RapierRigidBodyHandle, &RapierContextEntityLink)>,
    worlds: Query<&RapierRigidBodySet>,
) {
    let t = &mut *telemetry;
    let rec = t.rec.clone();
    rec.set_time_sequence(
        "env_step",
        (counters.env_steps_total + t.step_offset) as i64,
    );
    if !t.ground_logged {
        for (status, accepted) in [("accepted", true), ("rejected", false)] {
            let _ = rec.log_static(
                format!("{}sampler/f_{status}", t.root),
                &rerun::SeriesPoints::new()
                    .with_colors([verdict_color(accepted)])
                    .with_names([format!("f, {status}")])
                    .with_marker_sizes([2.0]),
            );
        }
        let _ = rec.log_static("/", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP());
        // Under every lane, from a little behind the start to 20 m ahead.
        let lanes = instances.iter().count().max(1) as f32;
        let half_width = 0.5 * LANE_WIDTH * lanes + 0.5;
        let _ = rec.log_static(
            format!("{}world/ground", t.root),
            &rerun::Boxes3D::from_centers_and_half_sizes(
                [[9.0, 0.5 * LANE_WIDTH * (lanes - 1.0), -0.01]],
                [[11.0, half_width, 0.01]],
            )
            .with_colors([rerun::Color::from_rgb(200, 200, 190)]),
        );
        t.ground_logged = true;
    }
    // Verdicts first: a rejected instance has already been reset, but its prefix is still here.
    for verdict in verdicts.read() {
        let status = if verdict.accepted {
            "accepted"
        } else {
            "rejected"
        };
        let f = verdict
            .failure_probability
            .map_or("-".to_string(), |f| format!("{f:.3}"));
        let label = format!(
            "seed {} f {f} p {:.3} {status}",
            verdict.scenario_seed, verdict.acceptance_probability
        );
        let level = if verdict.accepted {
            rerun::TextLogLevel::INFO
        } else {
            rerun::TextLogLevel::WARN
        };
        let _ = rec.log(
            format!("{}verdicts/log", t.root),
            &rerun::TextLog::new(format!("instance {}: {label}", verdict.instance))
                .with_level(level),
        );
        if let Some(prefix) = t.prefixes.get(&verdict.instance).filter(|p| !p.is_empty()) {
            let mut strip = rerun::LineStrips3D::new([prefix.clone()])
                .with_colors([verdict_color(verdict.accepted)]);
            // Labels only on the tracked instances: dozens of them would hide the bodies. The
            // log line carries every verdict's figures.
            if verdict.instance < t.config.instances {
                strip =
                    strip.with_labels([format!("f {f} p {:.2}", verdict.acceptance_probability)]);
            }
            let _ = rec.log(
                format!("{}verdicts/{status}/instance_{}", t.root, verdict.instance),
                &strip,
            );
        }
        if let Some(f) = verdict.failure_probability {
            let _ = rec.log(
                format!("{}sampler/f_{status}", t.root),
                &rerun::Scalars::single(f as f64),
            );
        }
        t.verdicts_logged += 1;
    }
    // Outcomes of the accepted episodes that ended since the last step.
    if log.finished.len() < t.finished_logged {
        t.finished_logged = 0;
    }
    for episode in &log.finished[t.finished_logged..] {
        let text = match episode.end {
            EpisodeEnd::Terminated => {
                format!("seed {}: failed at step {}", episode.seed, episode.length)
            }
            EpisodeEnd::Truncated => {
                format!("seed {}: survived ({} steps)", episode.seed, episode.length)
            }
            EpisodeEnd::NonFinite => format!(
                "seed {}: physics not finite at step {}",
                episode.seed, episode.length
            ),
            EpisodeEnd::Rejected => continue,
        };
        let level = if episode.end == EpisodeEnd::Truncated {
            rerun::TextLogLevel::INFO
        } else {
            rerun::TextLogLevel::WARN
        };
        let stratum = episode
            .stratum
            .map_or(String::new(), |s| format!(" [{}]", s.name()));
        let _ = rec.log(
            format!("{}episodes/log", t.root),
            &rerun::TextLog::new(format!("instance {}: {text}{stratum}", episode.instance))
                .with_level(level),
        );
        // How strongly the verdict favoured the episodes that went on to fail: their keep
        // probabilities beside those of the others, as the report's table gives them pooled.
        if let Some(p) = episode.acceptance_probability {
            let outcome = if episode.end == EpisodeEnd::Terminated {
                "failed"
            } else {
                "not_failed"
            };
            let _ = rec.log(
                format!("{}sampler/keep_p_{outcome}", t.root),
                &rerun::Scalars::single(p as f64),
            );
        }
    }
    t.finished_logged = log.finished.len();
    // Prefix paths of every instance; bodies of the tracked ones.
    for (instance, episode, reset, visual, marks) in &instances {
        let Some(visual) = visual else {
            continue;
        };
        if !is_running(episode, reset) {
            continue;
        }
        let i = instance.index;
        let tracked_instance =
            i < t.config.instances && episode.counter % t.config.every_episodes.max(1) == 0;
        let prefix_done = episode.step != 0
            && t.prefixes
                .get(&i)
                .is_some_and(|prefix| prefix.len() >= t.prefix_len);
        // Past its prefix, an untracked instance has nothing to log: skip the pose lookup.
        if prefix_done && !tracked_instance {
            continue;
        }
        let Some((tracked, _)) = pose(visual.tracked, &handles, &worlds) else {
            continue;
        };
        let position = to_rr(tracked + offset(i));
        if episode.step == 0 {
            t.prefixes.insert(i, Vec::new());
            t.paths.insert(i, Vec::new());
        }
        let prefix = t.prefixes.entry(i).or_default();
        if prefix.len() < t.prefix_len {
            prefix.push(position);
        }
        if !tracked_instance {
            continue;
        }
        t.paths.entry(i).or_default().push(position);
        let pushed = marks.is_some_and(|m| !m.pushes.is_empty());
        let pushes_shown = t.pushes_shown.contains(&i);
        if episode.step % t.config.every_steps.max(1) != 0 && !pushed && !pushes_shown {
            continue;
        }
        rec.set_time_sequence("episode_step", episode.step as i64);
        let base = format!("{}world/instance_{i}", t.root);
        if let Some(marks) = marks {
            log_marks(
                &rec,
                &base,
                marks,
                offset(i),
                episode.step == 0,
                pushes_shown,
            );
            if pushed {
                t.pushes_shown.insert(i);
            } else {
                t.pushes_shown.remove(&i);
            }
        }
        if !t.shapes_logged.get(&i).copied().unwrap_or(false) {
            for (_, name, shapes) in &visual.bodies {
                log_shapes(&rec, &format!("{base}/{name}"), shapes);
            }
            t.shapes_logged.insert(i, true);
        }
        for (entity, name, _) in &visual.bodies {
            if let Some((translation, q)) = pose(*entity, &handles, &worlds) {
                let _ = rec.log(
                    format!("{base}/{name}"),
                    &rerun::Transform3D::from_translation_rotation(
                        to_rr(translation + offset(i)),
                        rerun::Quaternion::from_xyzw([q.x, q.y, q.z, q.w]),
                    ),
                );
            }
        }
        if let Some(path) = t.paths.get(&i) {
            let _ = rec.log(
                format!("{base}/torso_path"),
                &rerun::LineStrips3D::new([path.clone()])
                    .with_colors([rerun::Color::from_rgb(90, 90, 220)]),
            );
        }
        rec.reset_time();
        rec.set_time_sequence(
            "env_step",
            (counters.env_steps_total + t.step_offset) as i64,
        );
    }
}

/// Metres of arrow per N·s of push.
const PUSH_ARROW_SCALE: f32 = 0.05;

/// The scenario's scenery of an episode (logged at its first step) and the pushes of this step
/// as arrows at the torso (cleared at the next logged step, `pushes_shown`).
fn log_marks(
    rec: &RecordingStream,
    base: &str,
    marks: &ScenarioMarks,
    offset: Vec3,
    first_step: bool,
    pushes_shown: bool,
) {
    if first_step && !marks.boxes.is_empty() {
        let (centers, half_sizes): (Vec<_>, Vec<_>) = marks
            .boxes
            .iter()
            // Drawn within the instance's lane: planar robots never leave y = 0, and the
            // colliders' full width would cover the neighbouring lanes.
            .map(|(c, h)| {
                let half = Vec3::new(h.x, h.y.min(0.45 * LANE_WIDTH), h.z);
                (to_rr(*c + offset), to_rr(half))
            })
            .unzip();
        let _ = rec.log(
            format!("{base}/terrain"),
            &rerun::Boxes3D::from_centers_and_half_sizes(centers, half_sizes)
                .with_colors([rerun::Color::from_rgb(150, 120, 80)]),
        );
    }
    if marks.pushes.is_empty() {
        if pushes_shown {
            let _ = rec.log(format!("{base}/push"), &rerun::Clear::flat());
        }
    } else {
        let (origins, vectors): (Vec<_>, Vec<_>) = marks
            .pushes
            .iter()
            .map(|(p, impulse)| (to_rr(*p + offset), to_rr(*impulse * PUSH_ARROW_SCALE)))
            .unzip();
        let labels = marks
            .pushes
            .iter()
            .map(|(_, impulse)| format!("push {:.1} N·s", impulse.length()));
        let _ = rec.log(
            format!("{base}/push"),
            &rerun::Arrows3D::from_vectors(vectors)
                .with_origins(origins)
                .with_labels(labels)
                .with_colors([rerun::Color::from_rgb(230, 120, 20)]),
        );
    }
}

fn log_shapes(rec: &RecordingStream, path: &str, shapes: &[BodyShape]) {
    let (mut lengths, mut radii, mut centers, mut rotations) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut boxes, mut cylinders) = (Vec::new(), Vec::new());
    let (mut sphere_centers, mut sphere_radii) = (Vec::new(), Vec::new());
    for shape in shapes {
        match shape {
            BodyShape::Capsule { from, to, radius } => {
                let axis = *to - *from;
                let length = axis.length();
                // Rerun's capsules run along +z from their translation.
                let rotation = Quat::from_rotation_arc(Vec3::Z, axis.normalize_or(Vec3::Z));
                lengths.push(length);
                radii.push(*radius);
                centers.push(to_rr(*from));
                rotations.push(to_quaternion(rotation));
            }
            BodyShape::Cuboid {
                center,
                half_size,
                rotation,
            } => boxes.push((to_rr(*center), to_rr(*half_size), to_quaternion(*rotation))),
            BodyShape::Cylinder { from, to, radius } => {
                let axis = *to - *from;
                // Rerun's cylinders are centred on their translation, along +z.
                let rotation = Quat::from_rotation_arc(Vec3::Z, axis.normalize_or(Vec3::Z));
                cylinders.push((
                    to_rr((*from + *to) / 2.0),
                    axis.length(),
                    *radius,
                    to_quaternion(rotation),
                ));
            }
            BodyShape::Sphere { center, radius } => {
                sphere_centers.push(to_rr(*center));
                sphere_radii.push(*radius);
            }
        }
    }
    if !sphere_centers.is_empty() {
        let _ = rec.log_static(
            path.to_string() + "/sphere",
            &rerun::Ellipsoids3D::from_centers_and_radii(sphere_centers, sphere_radii)
                .with_colors([rerun::Color::from_rgb(205, 150, 90)]),
        );
    }
    if !lengths.is_empty() {
        let _ = rec.log_static(
            path.to_string() + "/shape",
            &rerun::Capsules3D::from_lengths_and_radii(lengths, radii)
                .with_translations(centers)
                .with_quaternions(rotations)
                .with_colors([rerun::Color::from_rgb(205, 150, 90)]),
        );
    }
    if !boxes.is_empty() {
        let (centers, half_sizes, rotations): (Vec<_>, Vec<_>, Vec<_>) =
            boxes
                .into_iter()
                .fold(Default::default(), |mut out, (c, h, r)| {
                    out.0.push(c);
                    out.1.push(h);
                    out.2.push(r);
                    out
                });
        let _ = rec.log_static(
            path.to_string() + "/box",
            &rerun::Boxes3D::from_centers_and_half_sizes(centers, half_sizes)
                .with_quaternions(rotations)
                .with_colors([rerun::Color::from_rgb(120, 120, 130)]),
        );
    }
    if !cylinders.is_empty() {
        let centers: Vec<_> = cylinders.iter().map(|c| c.0).collect();
        let lengths: Vec<_> = cylinders.iter().map(|c| c.1).collect();
        let radii: Vec<_> = cylinders.iter().map(|c| c.2).collect();
        let rotations: Vec<_> = cylinders.iter().map(|c| c.3).collect();
        let _ = rec.log_static(
            path.to_string() + "/cylinder",
            &rerun::Cylinders3D::from_lengths_and_radii(lengths, radii)
                .with_centers(centers)
                .with_quaternions(rotations)
                .with_colors([rerun::Color::from_rgb(205, 150, 90)]),
        );
    }
}

fn to_quaternion(rotation: Quat) -> rerun::Quaternion {
    rerun::Quaternion::from_xyzw([rotation.x, rotation.y, rotation.z, rotation.w])
}

/// Logs one `metrics.jsonl` line as scalars, at its `global_step` plus `step_offset` (the
/// agent's age when the run started), under `root`.
pub fn log_metrics(
    rec: &RecordingStream,
    root: &str,
    step_offset: u64,
    line: &serde_json::Map<String, serde_json::Value>,
) {
    let Some(step) = line.get("global_step").and_then(|v| v.as_u64()) else {
        return;
    };
    rec.set_time_sequence("env_step", (step + step_offset) as i64);
    for (key, value) in line {
        let prefixed = ["charts/", "losses/", "sampler/", "coach/"]
            .iter()
            .any(|p| key.starts_with(p));
        if let (true, Some(v)) = (prefixed, value.as_f64()) {
            let _ = rec.log(format!("{root}{key}"), &rerun::Scalars::single(v));
        }
    }
}

/// Logs CoachNet's quality on held-out episodes (Table 1) under `root` at env step `step`:
/// `coach/<wsp|mlp>/{mean_p_fail_on_failed, mean_p_fail_on_success, auc, brier}` as scalars and
/// `coach/<wsp|mlp>/calibration` as a bar chart of the observed failure rate in each tenth of
/// predicted p(fail) (0 for an empty bin).
pub fn log_coach_quality(rec: &RecordingStream, root: &str, step: u64, report: &CoachEvalReport) {
    rec.set_time_sequence("env_step", step as i64);
    for (name, quality) in [("wsp", &report.wsp), ("mlp", &report.mlp)] {
        for (key, value) in [
            ("mean_p_fail_on_failed", quality.mean_p_fail_on_failed),
            ("mean_p_fail_on_success", quality.mean_p_fail_on_success),
            ("auc", quality.auc),
            ("brier", Some(quality.brier)),
        ] {
            if let Some(v) = value {
                let _ = rec.log(
                    format!("{root}coach/{name}/{key}"),
                    &rerun::Scalars::single(v),
                );
            }
        }
        let observed: Vec<f64> = quality
            .calibration
            .iter()
            .map(|bin| bin.observed_failure_rate.unwrap_or(0.0))
            .collect();
        let _ = rec.log(
            format!("{root}coach/{name}/calibration"),
            &rerun::BarChart::new(observed),
        );
    }
}
