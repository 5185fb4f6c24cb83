//! The locomotion tasks' `[scenario]` section: families of scenario variation, each off by
//! default. With every family off a scenario is Roboschool's reset (joint angles uniform in
//! ±0.1 rad, zero velocity on flat ground), drawn exactly as before the families existed.
//!
//! Every draw comes from the scenario seed (each family from its own stream of it), so one
//! scenario seed is one scenario in training, evaluation, replay and predictability, and turning
//! one family on does not change what another draws.

use serde::{Deserialize, Serialize};

use crate::config::ranges::{float_range, int_range, out_of_range};
use crate::config::{Config, WorldLayout};
use crate::env::ScenarioFamilies;
use crate::error::Result;

/// Which families vary from scenario to scenario, and how.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct ScenarioConfig {
    /// Blocks along the path, and a forward height scan in the observation.
    pub terrain: TerrainConfig,
    /// Impulses on the torso during the episode.
    pub push: PushConfig,
    /// A wider initial state.
    pub init: InitConfig,
    /// Body masses, ground friction and actuator strength.
    pub dynamics: DynamicsConfig,
}

impl ScenarioConfig {
    /// Whether any family is on.
    pub fn any_enabled(&self) -> bool {
        self.terrain.enabled || self.push.enabled || self.init.enabled || self.dynamics.enabled
    }

    /// Whether a family that changes the physics world itself (terrain colliders, friction,
    /// masses) is on: those need a world per instance.
    pub fn changes_the_world(&self) -> bool {
        self.terrain.enabled || self.dynamics.enabled
    }

    /// The scenario distribution in words, for reports: every family that is on, or the paper's
    /// reset when none is.
    pub fn describe(&self) -> String {
        let mut parts = Vec::new();
        let t = &self.terrain;
        if t.enabled {
            parts.push(format!(
                "terrain ({} blocks, hard with probability {}: {} m high, else {} m; the first \
                 {} m ahead, each {} m long, {} m apart; a {}-point height scan from {} m ahead \
                 every {} m)",
                t.blocks,
                t.hard_share,
                span(t.hard_height),
                span(t.easy_height),
                span(t.first_block),
                span(t.length),
                span(t.gap),
                t.scan_rays,
                t.scan_start,
                t.scan_spacing
            ));
        }
        let p = &self.push;
        if p.enabled {
            let sizes = match p.hard_impulse {
                Some(hard) => format!(
                    "hard with probability {}: {} N·s{}, else {} N·s",
                    p.hard_share,
                    span(hard),
                    p.hard_direction
                        .map_or(String::new(), |d| format!(" {}", d.name())),
                    span(p.impulse)
                ),
                None => format!("{} N·s", span(p.impulse)),
            };
            parts.push(format!(
                "pushes ({} per episode at steps {}, {sizes}, within ±{} rad of the horizontal{})",
                span([p.count[0] as f32, p.count[1] as f32]),
                span([p.step[0] as f32, p.step[1] as f32]),
                p.max_elevation,
                if p.observe {
                    "; the next one observed ahead"
                } else {
                    ""
                }
            ));
        }
        let i = &self.init;
        let d = &self.dynamics;
        if i.enabled {
            let [vx, vz, w] = i.torso_velocity;
            parts.push(format!(
                "a wider initial state (joints ±{} rad, torso ±{vx} m/s forward, ±{vz} m/s up, \
                 ±{w} rad/s pitch{})",
                i.joint_spread,
                if t.enabled || p.has_strata() || d.has_strata() {
                    String::new()
                } else {
                    format!(
                        "; hard: the outer {} of the torso velocities, its largest component \
                         over its half-width above {:.3}",
                        i.hard_share,
                        i.hard_threshold()
                    )
                }
            ));
        }
        if d.enabled {
            let friction = match d.hard_friction {
                Some(hard) => format!(
                    "hard with probability {}: ×{}, else ×{}",
                    d.hard_share,
                    span(hard),
                    span(d.friction_scale)
                ),
                None => format!("×{}", span(d.friction_scale)),
            };
            parts.push(format!(
                "dynamics (mass ×{}, friction {friction}, strength ×{}{})",
                span(d.mass_scale),
                span(d.strength_scale),
                if d.observe { ", observed" } else { "" }
            ));
        }
        if parts.is_empty() {
            "the paper's reset (joints ±0.1 rad, zero velocity, flat ground)".into()
        } else {
            parts.join("; ")
        }
    }

    /// Checks every value of the section, naming the key on failure.
    pub fn validate(&self) -> Result<()> {
        let t = &self.terrain;
        float_range("scenario.terrain.hard_share", t.hard_share, 0.0, 1.0)?;
        int_range("scenario.terrain.blocks", t.blocks as u64, 1, 64)?;
        range_within("scenario.terrain.first_block", t.first_block, -10.0, 100.0)?;
        range_within("scenario.terrain.gap", t.gap, 0.0, 100.0)?;
        range_within("scenario.terrain.length", t.length, 0.01, 100.0)?;
        range_within("scenario.terrain.easy_height", t.easy_height, 0.0, 2.0)?;
        range_within("scenario.terrain.hard_height", t.hard_height, 0.0, 2.0)?;
        int_range("scenario.terrain.scan_rays", t.scan_rays as u64, 1, 256)?;
        float_range(
            "scenario.terrain.scan_start",
            t.scan_start as f64,
            -10.0,
            10.0,
        )?;
        if !(t.scan_spacing.is_finite() && t.scan_spacing > 0.0 && t.scan_spacing <= 10.0) {
            return Err(out_of_range(
                "scenario.terrain.scan_spacing",
                &t.scan_spacing.to_string(),
                "a spacing in (0, 10] m",
            ));
        }
        let p = &self.push;
        let [lo, hi] = p.count;
        if lo > hi || hi > 64 {
            return Err(out_of_range(
                "scenario.push.count",
                &format!("[{lo}, {hi}]"),
                "[lo, hi] with 0 <= lo <= hi <= 64",
            ));
        }
        let [lo, hi] = p.step;
        if lo > hi || hi > 1_000_000 {
            return Err(out_of_range(
                "scenario.push.step",
                &format!("[{lo}, {hi}]"),
                "[lo, hi] control steps with lo <= hi <= 1000000",
            ));
        }
        range_within("scenario.push.impulse", p.impulse, 0.0, 10_000.0)?;
        if let Some(hard) = p.hard_impulse {
            range_within("scenario.push.hard_impulse", hard, 0.0, 10_000.0)?;
        }
        float_range("scenario.push.hard_share", p.hard_share, 0.0, 1.0)?;
        float_range(
            "scenario.push.max_elevation",
            p.max_elevation as f64,
            0.0,
            std::f64::consts::FRAC_PI_2,
        )?;
        let i = &self.init;
        float_range(
            "scenario.init.joint_spread",
            i.joint_spread as f64,
            0.0,
            3.2,
        )?;
        for (k, name) in ["forward", "vertical", "pitch"].iter().enumerate() {
            let v = i.torso_velocity[k];
            if !(v.is_finite() && (0.0..=20.0).contains(&v)) {
                return Err(out_of_range(
                    "scenario.init.torso_velocity",
                    &format!("{:?}", i.torso_velocity),
                    &format!("three half-widths in [0, 20] (the {name} one is {v})"),
                ));
            }
        }
        float_range("scenario.init.hard_share", i.hard_share, 0.0, 1.0)?;
        let d = &self.dynamics;
        range_within("scenario.dynamics.mass_scale", d.mass_scale, 0.05, 20.0)?;
        range_within(
            "scenario.dynamics.friction_scale",
            d.friction_scale,
            0.0,
            20.0,
        )?;
        range_within(
            "scenario.dynamics.strength_scale",
            d.strength_scale,
            0.0,
            20.0,
        )?;
        if let Some(hard) = d.hard_friction {
            range_within("scenario.dynamics.hard_friction", hard, 0.0, 20.0)?;
        }
        float_range("scenario.dynamics.hard_share", d.hard_share, 0.0, 1.0)?;
        Ok(())
    }
}

/// Terrain: `blocks` boxes on the ground along the direction of travel (+x), each a step up onto
/// a raised block and a step down off it.
///
/// A scenario is *hard* with probability `hard_share`, and then every block's height is drawn
/// from `hard_height`; otherwise from `easy_height`: common easy scenarios and rare hard ones.
/// The first block's near edge lies `first_block` ahead of the robot's start, every next block
/// `gap` after the previous one's far edge, each block `length` long. Every range `[lo, hi]` is
/// drawn uniformly. Blocks span ±1 m across the path, so a planar robot cannot pass beside them.
///
/// The observation gains `scan_rays` entries after Roboschool's: the terrain height (m above the
/// flat ground) under points `scan_start + k * scan_spacing` metres ahead of the torso, `k = 0..
/// scan_rays` — what vertical rays cast down onto the terrain would hit.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct TerrainConfig {
    /// Whether the family is on.
    pub enabled: bool,
    /// Probability that a scenario is hard, 0..1.
    pub hard_share: f64,
    /// Blocks per scenario.
    pub blocks: usize,
    /// Distance from the start to the first block's near edge, m (negative: the first block
    /// reaches under or behind the start).
    pub first_block: [f32; 2],
    /// Flat ground between consecutive blocks, m.
    pub gap: [f32; 2],
    /// Length of a block along the path, m.
    pub length: [f32; 2],
    /// Block height in an easy scenario, m.
    pub easy_height: [f32; 2],
    /// Block height in a hard scenario, m.
    pub hard_height: [f32; 2],
    /// Points of the height scan.
    pub scan_rays: usize,
    /// Distance of the first scan point ahead of the torso, m.
    pub scan_start: f32,
    /// Spacing of the scan points, m.
    pub scan_spacing: f32,
}

impl Default for TerrainConfig {
    fn default() -> Self {
        TerrainConfig {
            enabled: false,
            hard_share: 0.2,
            blocks: 6,
            first_block: [0.6, 1.6],
            gap: [0.8, 2.0],
            length: [0.3, 1.0],
            easy_height: [0.01, 0.04],
            hard_height: [0.10, 0.20],
            scan_rays: 12,
            scan_start: 0.25,
            scan_spacing: 0.25,
        }
    }
}

/// Pushes: `count` impulses on the torso per episode, each at a control step drawn from `step`
/// (a push at step `k` acts during the step from `k` to `k + 1`, as a constant force of
/// `impulse / control_dt` over its substeps), of a size drawn from `impulse` (N·s), forward or
/// backward with equal probability, at an elevation above the horizontal drawn from
/// `±max_elevation` (rad), in the robot's plane of motion.
///
/// With `hard_impulse` set the family declares strata, as terrain does: a scenario is hard with
/// probability `hard_share`, and its pushes' sizes are then drawn from `hard_impulse` instead of
/// `impulse`. Rare strong pushes among common weak ones make a hard stratum that a prefix sees
/// coming when `observe` is on.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct PushConfig {
    /// Whether the family is on.
    pub enabled: bool,
    /// Pushes per episode, an integer range.
    pub count: [u32; 2],
    /// Control step of each push.
    pub step: [u32; 2],
    /// Size of each impulse, N·s.
    pub impulse: [f32; 2],
    /// Largest angle of a push above or below the horizontal, rad.
    pub max_elevation: f32,
    /// Whether the observation shows the next push coming: three entries after the others,
    /// the control steps until it divided by 100, and its impulse's forward and vertical parts
    /// divided by 10 N·s (all zero once no push is left), so that a prefix can see a push the
    /// episode has not yet met.
    pub observe: bool,
    /// Size of each impulse in a hard scenario, N·s; unset, the family has no strata and every
    /// size comes from `impulse`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hard_impulse: Option<[f32; 2]>,
    /// Probability that a scenario is hard, 0..1 (read only with `hard_impulse`).
    pub hard_share: f64,
    /// Which way a hard scenario's pushes point; unset, forward or backward with equal
    /// probability, as an easy scenario's always do. One direction makes the hard case one
    /// skill to learn (read only with `hard_impulse`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hard_direction: Option<PushDirection>,
}

/// Which way a push points along the robot's direction of travel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PushDirection {
    /// Along +x, the way the robot walks.
    Forward,
    /// Along −x, against it.
    Backward,
}

impl PushDirection {
    /// The sign of the push's forward component.
    pub fn sign(self) -> f32 {
        match self {
            PushDirection::Forward => 1.0,
            PushDirection::Backward => -1.0,
        }
    }

    fn name(self) -> &'static str {
        match self {
            PushDirection::Forward => "forward",
            PushDirection::Backward => "backward",
        }
    }
}

impl PushConfig {
    /// Whether the family is on and declares strata (`hard_impulse` set).
    pub fn has_strata(&self) -> bool {
        self.enabled && self.hard_impulse.is_some()
    }
}

impl Default for PushConfig {
    fn default() -> Self {
        PushConfig {
            enabled: false,
            count: [1, 2],
            step: [20, 200],
            impulse: [5.0, 15.0],
            max_elevation: 0.3,
            observe: false,
            hard_impulse: None,
            hard_share: 0.2,
            hard_direction: None,
        }
    }
}

/// A wider initial state: every actuated joint uniform in `±joint_spread` rad (clipped to its
/// range) and the torso's planar velocity `[forward m/s, up m/s, pitch rad/s]` uniform in
/// `±torso_velocity`. Off, the paper's reset: ±0.1 rad and zero velocity.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct InitConfig {
    /// Whether the family is on.
    pub enabled: bool,
    /// Half-width of the joint offsets, rad.
    pub joint_spread: f32,
    /// Half-widths of the torso's initial forward, vertical and pitch velocity (m/s, m/s, rad/s).
    pub torso_velocity: [f32; 3],
    /// The family's strata: a scenario is hard when its torso velocity lies in this outer share
    /// of its distribution (see [`init_stratum`](crate::envs::locomotion::scenario::init_stratum)),
    /// 0..1. It changes no draw; it names the scenarios furthest from rest, for the arms that
    /// draw by stratum and the report's figures per stratum.
    pub hard_share: f64,
}

impl InitConfig {
    /// The threshold of the family's strata: `(1 - hard_share)^(1/k)` for the `k` velocity
    /// components with a positive half-width (1 where there are none); a scenario whose largest
    /// `|v_i| / h_i` exceeds it is hard
    /// ([`init_stratum`](crate::envs::locomotion::scenario::init_stratum)).
    pub fn hard_threshold(&self) -> f64 {
        let k = self.torso_velocity.iter().filter(|&&h| h > 0.0).count();
        if k == 0 {
            return 1.0;
        }
        (1.0 - self.hard_share).powf(1.0 / k as f64)
    }
}

impl Default for InitConfig {
    fn default() -> Self {
        InitConfig {
            enabled: false,
            joint_spread: 0.3,
            torso_velocity: [0.5, 0.3, 0.5],
            hard_share: 0.25,
        }
    }
}

/// Dynamics: per scenario, one scale of every body's mass, one of every friction coefficient
/// (ground, terrain and bodies alike, so that the contact friction scales by it), and one of
/// every actuator's torque, each uniform in its range. With `observe`, the observation gains the
/// three scales (mass, friction, strength) after everything else.
///
/// With `hard_friction` set the family declares strata, as terrain and pushes do: a scenario is
/// hard with probability `hard_share`, and its friction scale is then drawn from
/// `hard_friction` instead of `friction_scale`. Rare slippery ground among common grippy ground
/// makes a hard case that needs its own gait, and that a prefix sees with `observe` on (and in
/// the first steps' slip without it).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct DynamicsConfig {
    /// Whether the family is on.
    pub enabled: bool,
    /// Scale of every body's mass.
    pub mass_scale: [f32; 2],
    /// Scale of every friction coefficient.
    pub friction_scale: [f32; 2],
    /// Scale of every actuator's torque.
    pub strength_scale: [f32; 2],
    /// Whether the observation shows the three scales.
    pub observe: bool,
    /// Scale of every friction coefficient in a hard scenario; unset, the family has no strata
    /// and every scale comes from `friction_scale`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub hard_friction: Option<[f32; 2]>,
    /// Probability that a scenario is hard, 0..1 (read only with `hard_friction`).
    pub hard_share: f64,
}

impl DynamicsConfig {
    /// Whether the family is on and declares strata (`hard_friction` set).
    pub fn has_strata(&self) -> bool {
        self.enabled && self.hard_friction.is_some()
    }
}

impl Default for DynamicsConfig {
    fn default() -> Self {
        DynamicsConfig {
            enabled: false,
            mass_scale: [0.8, 1.2],
            friction_scale: [0.6, 1.2],
            strength_scale: [0.8, 1.2],
            observe: false,
            hard_friction: None,
            hard_share: 0.1,
        }
    }
}

fn span([lo, hi]: [f32; 2]) -> String {
    if lo == hi {
        format!("{lo}")
    } else {
        format!("{lo}-{hi}")
    }
}

/// A `[lo, hi]` range within `[min, max]`, named by its key.
fn range_within(key: &str, range: [f32; 2], min: f32, max: f32) -> Result<()> {
    let [lo, hi] = range;
    if !(lo.is_finite() && hi.is_finite()) || lo > hi || lo < min || hi > max {
        return Err(out_of_range(
            key,
            &format!("[{lo}, {hi}]"),
            &format!("[lo, hi] with {min} <= lo <= hi <= {max}"),
        ));
    }
    Ok(())
}

impl ScenarioFamilies for ScenarioConfig {
    fn validate(&self, config: &Config) -> Result<()> {
        ScenarioConfig::validate(self)?;
        if self.changes_the_world() && config.physics.worlds == WorldLayout::Shared {
            return Err(out_of_range(
                "physics.worlds",
                "\"shared\"",
                "\"separate\" while scenario.terrain or scenario.dynamics is on: their colliders \
                 and frictions belong to one instance's world",
            ));
        }
        Ok(())
    }

    fn describe(&self) -> String {
        ScenarioConfig::describe(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_description_names_every_family_that_is_on() {
        let mut config = ScenarioConfig::default();
        assert_eq!(
            config.describe(),
            "the paper's reset (joints ±0.1 rad, zero velocity, flat ground)"
        );
        config.init.enabled = true;
        config.init.joint_spread = 0.2;
        config.init.torso_velocity = [0.5, 0.2, 0.5];
        config.push.enabled = true;
        config.push.count = [1, 1];
        config.push.step = [20, 200];
        config.push.impulse = [5.0, 15.0];
        config.push.max_elevation = 0.3;
        assert_eq!(
            config.describe(),
            "pushes (1 per episode at steps 20-200, 5-15 N·s, within ±0.3 rad of the \
             horizontal); a wider initial state (joints ±0.2 rad, torso ±0.5 m/s forward, \
             ±0.2 m/s up, ±0.5 rad/s pitch; hard: the outer 0.25 of the torso velocities, its \
             largest component over its half-width above 0.909)"
        );
        // With terrain on, terrain's strata are the ones used, and the init family names none.
        config.terrain.enabled = true;
        assert!(config.describe().ends_with("±0.5 rad/s pitch)"));
        config.push.hard_impulse = Some([10.0, 14.0]);
        config.push.hard_share = 0.15;
        assert!(config.describe().contains(
            "pushes (1 per episode at steps 20-200, hard with probability 0.15: 10-14 N·s, else \
             5-15 N·s, within"
        ));
        // Dynamics strata: slippery ground at its own share, named; and, with neither terrain
        // nor push strata on, they take the init family's place.
        config.dynamics.enabled = true;
        config.dynamics.hard_friction = Some([0.02, 0.06]);
        assert!(config.describe().ends_with(
            "dynamics (mass ×0.8-1.2, friction hard with probability 0.1: ×0.02-0.06, else \
             ×0.6-1.2, strength ×0.8-1.2)"
        ));
        config.terrain.enabled = false;
        config.push.hard_impulse = None;
        assert!(
            config
                .describe()
                .contains("±0.5 rad/s pitch); dynamics (mass")
        );
    }
}
