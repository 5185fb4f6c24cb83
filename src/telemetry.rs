//! Rerun telemetry: the Telemetry stage logs bodies, verdicts and outcomes; the driver logs the
//! time series. A disabled stream costs nothing: without a sink no telemetry system is added.
//!
//! Entity paths (all on the `env_step` timeline, bodies also on `episode_step`; `env_step` counts
//! the agent's environment steps over all stages, so an experiment's stage-2 runs continue
//! stage 1's timeline side by side):
//!
//! | path | what |
//! |---|---|
//! | `world/ground` | the ground plane (static) |
//! | `world/instance_<i>/<body>` | tracked instances' bodies: capsules or boxes with their transforms |
//! | `world/instance_<i>/torso_path` | the tracked body's path in the current episode |
//! | `verdicts/accepted/instance_<i>`, `verdicts/rejected/instance_<i>` | each verdict's prefix path (the first `l` positions of the tracked body), green or red (the tracked instances' labelled with `f` and `p`) |
//! | `verdicts/log` | one text line per verdict: seed, `f`, `p`, accepted or rejected |
//! | `sampler/f_accepted`, `sampler/f_rejected` | each scored prefix's `f`, as green or red points |
//! | `episodes/log` | one text line per finished accepted episode: seed, failed at step t or survived |
//! | `charts/*`, `losses/*`, `sampler/*`, `coach/*` | time series of `metrics.jsonl` (and CoachNet's quality when evaluated) |
//!
//! Instances are drawn side by side (0.6 m apart along y) although their physics worlds overlap.
//! In an experiment each run's paths sit under `seed-<s>/<stage1|vmc|adv>/`.

use bevy::prelude::*;
use rerun::RecordingStream;
use std::collections::HashMap;
use std::path::PathBuf;
use std::str::FromStr;

use crate::env::{EnvInstance, ResetRequest};
use crate::error::{Error, Result};
use crate::pipeline::{Episode, EpisodeEnd, EpisodeLog, StepCounters};
use crate::sampler::EpisodeVerdict;
use crate::systems::episodes::is_running;
use bevy_rapier3d::plugin::context::{RapierContextEntityLink, RapierRigidBodySet};
use bevy_rapier3d::prelude::RapierRigidBodyHandle;

/// Where the Rerun stream goes.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum RerunMode {
    /// No stream; telemetry costs nothing.
    #[default]
    Off,
    /// Write an `.rrd` file.
    Save(PathBuf),
    /// Stream to a running viewer (gRPC); `None` is the viewer's standard local address.
    Connect(Option<String>),
    /// Start a local viewer (`rerun` on the PATH) and stream to it.
    Spawn,
}

impl FromStr for RerunMode {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "off" => Ok(RerunMode::Off),
            "spawn" => Ok(RerunMode::Spawn),
            "connect" => Ok(RerunMode::Connect(None)),
            _ => {
                if let Some(path) = s.strip_prefix("save=") {
                    if path.is_empty() {
                        return Err(Error::InvalidConfig(
                            "--rerun save= needs a path, e.g. save=run.rrd".into(),
                        ));
                    }
                    Ok(RerunMode::Save(PathBuf::from(path)))
                } else if let Some(addr) = s.strip_prefix("connect=") {
                    Ok(RerunMode::Connect(Some(addr.to_string())))
                } else {
                    Err(Error::InvalidConfig(format!(
                        "--rerun `{s}`: expected off, save=<path.rrd>, connect, connect=<addr> or spawn"
                    )))
                }
            }
        }
    }
}

/// The viewer's standard local gRPC address.
pub const DEFAULT_VIEWER_URL: &str = "rerun+http://127.0.0.1:9876/proxy";

/// Opens the stream. `Save` checks that the file can be written (an error, before anything
/// runs); an unreachable or missing viewer gives one warning and `None` (the run goes on).
pub fn open(mode: &RerunMode, application: &'static str) -> Result<Option<RecordingStream>> {
    let builder = rerun::RecordingStreamBuilder::new(application);
    match mode {
        RerunMode::Off => Ok(None),
        RerunMode::Save(path) => {
            if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
                std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
            }
            std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
            builder
                .save(path)
                .map(Some)
                .map_err(|e| Error::io(path, std::io::Error::other(e.to_string())))
        }
        RerunMode::Connect(url) => {
            let url = url
                .clone()
                .unwrap_or_else(|| DEFAULT_VIEWER_URL.to_string());
            if !viewer_listening(&url) {
                eprintln!("warning: no Rerun viewer answers at {url}; going on without telemetry");
                return Ok(None);
            }
            match builder.connect_grpc_opts(url.clone()) {
                Ok(rec) => Ok(Some(rec)),
                Err(e) => {
                    eprintln!(
                        "warning: cannot stream to the Rerun viewer at {url} ({e}); going on without telemetry"
                    );
                    Ok(None)
                }
            }
        }
        RerunMode::Spawn => match builder.spawn() {
            Ok(rec) => Ok(Some(rec)),
            Err(e) => {
                eprintln!(
                    "warning: cannot start a Rerun viewer ({e}); is `rerun` installed (`cargo install rerun-cli` or `pip install rerun-sdk`)? Going on without telemetry"
                );
                Ok(None)
            }
        },
    }
}

/// The viewer layout for runs under `roots` (each `""` or ending with `/`, as
/// [`TelemetrySink::root`]): on the left one tab per run with its bodies and verdict prefixes in
/// 3D above its verdict and outcome log (ADV runs' tabs first); on the right the time series of
/// every run overlaid (sampler, each prefix's `f` by verdict, episode return, failures, CoachNet
/// loss), so VMC and ADV share axes.
///
/// Rerun's entity-path queries only take a trailing `/**` wildcard, so the queries are spelled out
/// per run.
pub fn layout(roots: &[String]) -> rerun::blueprint::Blueprint {
    use rerun::blueprint::{
        BarChartView, Blueprint, BlueprintPanel, ContainerLike, Horizontal, SelectionPanel,
        Spatial3DView, Tabs, TextLogView, TimePanel, TimeSeriesView, Vertical,
        components::PanelState,
    };
    let name = |root: &str| {
        let trimmed = root.trim_end_matches('/');
        if trimmed.is_empty() {
            "run".to_string()
        } else {
            trimmed.to_string()
        }
    };
    // ADV runs first: they are the ones with rejected episodes to look at.
    let mut ordered: Vec<&String> = roots.iter().collect();
    ordered.sort_by_key(|root| !root.ends_with("adv/"));
    let tabs: Vec<ContainerLike> = ordered
        .into_iter()
        .map(|root| {
            let world = Spatial3DView::new(format!("{}: bodies and verdicts", name(root)))
                .with_origin("/")
                .with_contents([
                    format!("+ /{root}world/**"),
                    format!("+ /{root}verdicts/accepted/**"),
                    format!("+ /{root}verdicts/rejected/**"),
                ]);
            let log = TextLogView::new(format!("{}: verdicts and outcomes", name(root)))
                .with_contents([
                    format!("+ /{root}verdicts/log"),
                    format!("+ /{root}episodes/log"),
                    format!("+ /{root}replay/**"),
                ]);
            let mut rows: Vec<ContainerLike> = vec![world.into(), log.into()];
            let mut shares = vec![3.0, 1.0];
            if root.ends_with("stage1/") {
                // Where CoachNet's Table 1 is logged: its calibration after stage 1.
                let calibration = Horizontal::new(["wsp", "mlp"].map(|model| {
                    BarChartView::new(format!(
                        "{}: {model} calibration (observed failure rate per tenth of p(fail))",
                        name(root)
                    ))
                    .with_contents([format!("+ /{root}coach/{model}/calibration")])
                    .into()
                }));
                rows.push(calibration.into());
                shares.push(1.0);
            }
            Vertical::new(rows)
                .with_name(name(root))
                .with_row_shares(shares)
                .into()
        })
        .collect();
    let series = |title: &str, suffixes: &[&str]| -> ContainerLike {
        TimeSeriesView::new(title)
            .with_contents(
                roots
                    .iter()
                    .flat_map(|root| suffixes.iter().map(move |s| format!("+ /{root}{s}")))
                    .collect::<Vec<_>>(),
            )
            .into()
    };
    let charts = Vertical::new([
        series(
            "sampler: acceptance rate, mu, mean f",
            &["sampler/acceptance_rate", "sampler/mu", "sampler/mean_f"],
        ),
        series(
            "f of every scored prefix: accepted, rejected",
            &["sampler/f_accepted", "sampler/f_rejected"],
        ),
        series("episode return", &["charts/episode_return"]),
        series("failures per update", &["charts/failures"]),
        series(
            "CoachNet loss",
            &["losses/coach", "losses/coach_bce", "losses/coach_mse"],
        ),
    ]);
    Blueprint::new(
        Horizontal::new([Tabs::new(tabs).into(), charts.into()]).with_column_shares([0.6, 0.4]),
    )
    // The tree and selection panels stay one click away; the views get the room.
    .with_blueprint_panel(BlueprintPanel::from_state(PanelState::Collapsed))
    .with_selection_panel(SelectionPanel::from_state(PanelState::Collapsed))
    .with_time_panel(TimePanel::new().with_timeline("env_step"))
}

/// Sends [`layout`] for `roots` as the recording's active and default blueprint.
pub fn send_layout(rec: &RecordingStream, roots: &[String]) {
    let activation = rerun::blueprint::BlueprintActivation {
        make_active: true,
        make_default: true,
    };
    if let Err(e) = layout(roots).send(rec, activation) {
        eprintln!("warning: cannot send the Rerun layout ({e}); the viewer will lay it out itself");
    }
}

/// Whether something accepts TCP connections at the host and port of a `rerun+http://` URL.
fn viewer_listening(url: &str) -> bool {
    let rest = url
        .split("://")
        .nth(1)
        .unwrap_or(url)
        .split('/')
        .next()
        .unwrap_or("");
    use std::net::ToSocketAddrs;
    let Ok(mut addrs) = rest.to_socket_addrs() else {
        return false;
    };
    addrs.any(|a| {
        std::net::TcpStream::connect_timeout(&a, std::time::Duration::from_millis(300)).is_ok()
    })
}

/// A shape of a body, in the body's frame.
#[derive(Debug, Clone, PartialEq)]
pub enum BodyShape {
    /// A capsule between two points.
    Capsule {
        /// One end, m.
        from: Vec3,
        /// Other end, m.
        to: Vec3,
        /// Radius, m.
        radius: f32,
    },
    /// A box with half sizes.
    Cuboid {
        /// Half extents, m.
        half_size: Vec3,
    },
}

/// What an environment shows of an instance: its bodies (entity, name, shapes) and the body
/// whose path is drawn. Environments put this on their instance entities; without it only
/// verdicts and outcomes are logged.
#[derive(Component, Debug, Clone)]
pub struct Visual {
    /// Bodies with their names and shapes.
    pub bodies: Vec<(Entity, String, Vec<BodyShape>)>,
    /// The body whose path is drawn (the torso, the cart).
    pub tracked: Entity,
}

/// Telemetry throttling.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TelemetryConfig {
    /// Bodies are logged for instances `0 .. instances`.
    pub instances: usize,
    /// ... every this many episodes of each of them (1: every episode).
    pub every_episodes: u64,
    /// ... every this many control steps.
    pub every_steps: u32,
}

impl Default for TelemetryConfig {
    fn default() -> Self {
        TelemetryConfig {
            instances: 1,
            every_episodes: 10,
            every_steps: 2,
        }
    }
}

/// The open stream and what telemetry remembers between steps.
#[derive(Resource)]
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
    instances: Query<(&EnvInstance, &Episode, &ResetRequest, Option<&Visual>)>,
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
        let _ = rec.log(
            format!("{}episodes/log", t.root),
            &rerun::TextLog::new(format!("instance {}: {text}", episode.instance))
                .with_level(level),
        );
    }
    t.finished_logged = log.finished.len();
    // Prefix paths of every instance; bodies of the tracked ones.
    for (instance, episode, reset, visual) in &instances {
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
        if episode.step % t.config.every_steps.max(1) != 0 {
            continue;
        }
        rec.set_time_sequence("episode_step", episode.step as i64);
        let base = format!("{}world/instance_{i}", t.root);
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

fn log_shapes(rec: &RecordingStream, path: &str, shapes: &[BodyShape]) {
    let (mut lengths, mut radii, mut centers, mut rotations) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut boxes = Vec::new();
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
                rotations.push(rerun::Quaternion::from_xyzw([
                    rotation.x, rotation.y, rotation.z, rotation.w,
                ]));
            }
            BodyShape::Cuboid { half_size } => boxes.push(to_rr(*half_size)),
        }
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
        let centers = vec![[0.0f32; 3]; boxes.len()];
        let _ = rec.log_static(
            path.to_string() + "/box",
            &rerun::Boxes3D::from_centers_and_half_sizes(centers, boxes)
                .with_colors([rerun::Color::from_rgb(120, 120, 130)]),
        );
    }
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
pub fn log_coach_quality(
    rec: &RecordingStream,
    root: &str,
    step: u64,
    report: &crate::coach::quality::CoachEvalReport,
) {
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

/// An open stream for one run: where it goes and under which entity-path prefix.
#[derive(Clone)]
pub struct TelemetrySink {
    /// The stream.
    pub rec: RecordingStream,
    /// Entity-path prefix (empty, or ending with `/`).
    pub root: String,
}

/// The `Telemetry` stage systems, added only when a stream is open.
pub struct TelemetryPlugin {
    /// The stream and settings, moved into the App on build.
    pub telemetry: std::sync::Mutex<Option<Telemetry>>,
}

impl Plugin for TelemetryPlugin {
    fn build(&self, app: &mut App) {
        let telemetry = self
            .telemetry
            .lock()
            .expect("telemetry plugin lock")
            .take()
            .expect("TelemetryPlugin is built once");
        app.insert_resource(telemetry)
            .add_systems(Last, log_step.in_set(crate::plugin::Telemetry));
    }
}
