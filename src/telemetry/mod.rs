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
//! [`trace`] writes a different record: every evaluated step as a line of JSON
//! (`eval --trace`), to set a trajectory beside another simulator's.
//!
//! Instances are drawn side by side (0.6 m apart along y) although their physics worlds overlap.
//! In an experiment each run's paths sit under `seed-<s>/<stage1|vmc|adv>/`.

pub mod layout;
pub mod log;
pub mod plugin;
pub mod stream;
pub mod trace;
