//! Rerun telemetry: the Telemetry stage logs bodies, verdicts and outcomes; the driver logs the
//! time series. A disabled stream costs nothing: without a sink no telemetry system is added.
//!
//! Entity paths (all on the `env_step` timeline, bodies also on `episode_step`):
//!
//! | path | what |
//! |---|---|
//! | `world/ground` | the ground plane (static) |
//! | `world/instance_<i>/<body>` | tracked instances' bodies: capsules or boxes with their transforms |
//! | `world/instance_<i>/torso_path` | the tracked body's path in the current episode |
//! | `verdicts/accepted/instance_<i>`, `verdicts/rejected/instance_<i>` | each verdict's prefix path (the first `l` positions of the tracked body), green or red, labelled with seed, `f` and `p` |
//! | `verdicts/log` | one text line per verdict: seed, `f`, `p`, accepted or rejected |
//! | `episodes/log` | one text line per finished accepted episode: seed, failed at step t or survived |
//! | `charts/*`, `losses/*`, `sampler/*`, `coach/*` | time series of `metrics.jsonl` (and CoachNet's quality when evaluated) |
//!
//! Instances are drawn side by side (1.5 m apart along y) although their physics worlds overlap.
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
    ) -> Self {
        Telemetry {
            rec,
            config,
            prefix_len,
            verdicts_logged: 0,
            root: root.to_string(),
            shapes_logged: HashMap::new(),
            paths: HashMap::new(),
            prefixes: HashMap::new(),
            ground_logged: false,
            finished_logged: 0,
        }
    }
}

/// The display offset of an instance.
fn offset(index: usize) -> Vec3 {
    Vec3::new(0.0, 1.5 * index as f32, 0.0)
}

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
    rec.set_time_sequence("env_step", counters.env_steps_total as i64);
    if !t.ground_logged {
        let _ = rec.log_static("/", &rerun::ViewCoordinates::RIGHT_HAND_Z_UP());
        let _ = rec.log_static(
            format!("{}world/ground", t.root),
            &rerun::Boxes3D::from_centers_and_half_sizes([[0.0, 0.0, -0.01]], [[20.0, 6.0, 0.01]])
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
            let color = if verdict.accepted {
                rerun::Color::from_rgb(40, 170, 60)
            } else {
                rerun::Color::from_rgb(210, 40, 40)
            };
            let _ = rec.log(
                format!("{}verdicts/{status}/instance_{}", t.root, verdict.instance),
                &rerun::LineStrips3D::new([prefix.clone()])
                    .with_colors([color])
                    .with_labels([label.clone()]),
            );
        }
        if let Some(f) = verdict.failure_probability {
            let _ = rec.log(
                format!("{}sampler/f", t.root),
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
        let tracked_instance =
            i < t.config.instances && episode.counter % t.config.every_episodes.max(1) == 0;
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
        rec.set_time_sequence("env_step", counters.env_steps_total as i64);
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

/// Logs one `metrics.jsonl` line as scalars, at its `global_step`, under `root`.
pub fn log_metrics(
    rec: &RecordingStream,
    root: &str,
    line: &serde_json::Map<String, serde_json::Value>,
) {
    let Some(step) = line.get("global_step").and_then(|v| v.as_i64()) else {
        return;
    };
    rec.set_time_sequence("env_step", step);
    for (key, value) in line {
        let prefixed = ["charts/", "losses/", "sampler/", "coach/"]
            .iter()
            .any(|p| key.starts_with(p));
        if let (true, Some(v)) = (prefixed, value.as_f64()) {
            let _ = rec.log(format!("{root}{key}"), &rerun::Scalars::single(v));
        }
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
