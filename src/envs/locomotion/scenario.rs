//! What a scenario draws for a locomotion robot beyond Roboschool's reset, as pure functions of
//! the config and the scenario's streams: the terrain, the pushes, the initial torso velocity and
//! the dynamics scales (see [`ScenarioConfig`] for the distributions).
//!
//! About 350 lines of draws and 300 of tests (shares and ranges over many draws, and values by
//! hand), in one file so that each draw is read beside what checks it.

use bevy::prelude::*;
use rand::RngExt;
use rand::rngs::Xoshiro256PlusPlus;
use serde::Serialize;

use crate::env::Stratum;
use crate::envs::locomotion::scenario_config::{
    DynamicsConfig, InitConfig, PushConfig, ScenarioConfig, TerrainConfig,
};
use crate::seed::Scenario;

/// Stream tags of the families ([`Scenario::family`]).
const TERRAIN_STREAM: u64 = 1;
const PUSH_STREAM: u64 = 2;
const INIT_STREAM: u64 = 3;
const DYNAMICS_STREAM: u64 = 4;

/// Half-width of a terrain block across the path, m.
pub const BLOCK_HALF_WIDTH: f32 = 1.0;

/// One block of terrain, in metres along the path from the robot's start.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Block {
    /// Near edge, m ahead of the start.
    pub start: f32,
    /// Length along the path, m.
    pub length: f32,
    /// Height above the flat ground, m.
    pub height: f32,
}

impl Block {
    /// The block's centre relative to the start (x along the path, z up) and its half sizes.
    pub fn center_and_half_size(&self) -> (Vec3, Vec3) {
        (
            Vec3::new(self.start + 0.5 * self.length, 0.0, 0.5 * self.height),
            Vec3::new(0.5 * self.length, BLOCK_HALF_WIDTH, 0.5 * self.height),
        )
    }
}

/// The terrain of one scenario.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TerrainLayout {
    /// Whether the scenario drew the hard heights.
    pub hard: bool,
    /// The blocks, nearest first; they never overlap.
    pub blocks: Vec<Block>,
}

fn uniform(rng: &mut Xoshiro256PlusPlus, [lo, hi]: [f32; 2]) -> f32 {
    if lo == hi {
        lo
    } else {
        rng.random_range(lo..=hi)
    }
}

/// Draws a scenario's terrain: hard with probability `hard_share`, then each block's length,
/// height and the flat ground before it.
pub fn draw_terrain(config: &TerrainConfig, scenario: &Scenario) -> TerrainLayout {
    let mut rng = scenario.family(TERRAIN_STREAM);
    let hard = rng.random_bool(config.hard_share);
    let heights = if hard {
        config.hard_height
    } else {
        config.easy_height
    };
    let mut start = uniform(&mut rng, config.first_block);
    let mut blocks = Vec::with_capacity(config.blocks);
    for k in 0..config.blocks {
        if k > 0 {
            start += uniform(&mut rng, config.gap);
        }
        let length = uniform(&mut rng, config.length);
        let height = uniform(&mut rng, heights);
        blocks.push(Block {
            start,
            length,
            height,
        });
        start += length;
    }
    TerrainLayout { hard, blocks }
}

/// The terrain's height at `x` metres from the start: the top of the block that covers `x`
/// (near edge included, far edge excluded), 0 on the flat ground.
pub fn terrain_height(layout: &TerrainLayout, x: f32) -> f32 {
    layout
        .blocks
        .iter()
        .filter(|b| x >= b.start && x < b.start + b.length)
        .map(|b| b.height)
        .fold(0.0, f32::max)
}

/// The height scan from a torso `x` metres from the start: the terrain height at
/// `x + scan_start + k * scan_spacing` for `k = 0..scan_rays`, m.
pub fn height_scan(layout: &TerrainLayout, config: &TerrainConfig, x: f32, out: &mut Vec<f32>) {
    out.extend((0..config.scan_rays).map(|k| {
        terrain_height(
            layout,
            x + config.scan_start + k as f32 * config.scan_spacing,
        )
    }));
}

/// One push: at control step `step` of the episode, an impulse `impulse` (N·s, world frame) on
/// the torso.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Push {
    /// Control step at which the push acts (during the step from `step` to `step + 1`).
    pub step: u32,
    /// Impulse, N·s, in the x-z plane (as `[x, y, z]` in JSON).
    #[serde(serialize_with = "vec3_as_array")]
    pub impulse: Vec3,
}

fn vec3_as_array<S: serde::Serializer>(v: &Vec3, serializer: S) -> Result<S::Ok, S::Error> {
    v.to_array().serialize(serializer)
}

/// A scenario's pushes and, where the family declares strata, whether it drew the hard sizes.
#[derive(Debug, Clone, PartialEq)]
pub struct PushPlan {
    /// Whether the scenario is hard; `None` without `hard_impulse`.
    pub hard: Option<bool>,
    /// The pushes, in the order of their steps.
    pub pushes: Vec<Push>,
}

/// Draws a scenario's pushes, in the order of their steps.
pub fn draw_pushes(config: &PushConfig, scenario: &Scenario) -> Vec<Push> {
    draw_push_plan(config, scenario).pushes
}

/// Draws a scenario's pushes and its stratum. With `hard_impulse` set, the stratum is the
/// stream's first draw (hard with probability `hard_share`) and picks the range every size comes
/// from; without it the stream is drawn as it always was.
pub fn draw_push_plan(config: &PushConfig, scenario: &Scenario) -> PushPlan {
    let mut rng = scenario.family(PUSH_STREAM);
    let hard = config
        .hard_impulse
        .map(|_| rng.random_bool(config.hard_share));
    let sizes = match (hard, config.hard_impulse) {
        (Some(true), Some(hard_sizes)) => hard_sizes,
        _ => config.impulse,
    };
    let [lo, hi] = config.count;
    let count = rng.random_range(lo..=hi);
    let mut pushes: Vec<Push> = (0..count)
        .map(|_| {
            let step = rng.random_range(config.step[0]..=config.step[1]);
            let size = uniform(&mut rng, sizes);
            // The coin is drawn either way, so that a hard direction leaves every other
            // draw of the scenario as it was.
            let coin = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            let forward = match (hard, config.hard_direction) {
                (Some(true), Some(direction)) => direction.sign(),
                _ => coin,
            };
            let elevation = uniform(&mut rng, [-config.max_elevation, config.max_elevation]);
            Push {
                step,
                impulse: Vec3::new(
                    forward * size * elevation.cos(),
                    0.0,
                    size * elevation.sin(),
                ),
            }
        })
        .collect();
    pushes.sort_by_key(|p| p.step);
    PushPlan { hard, pushes }
}

/// Draws the torso's initial planar velocity `[forward m/s, up m/s, pitch rad/s]`.
pub fn draw_torso_velocity(config: &InitConfig, scenario: &Scenario) -> [f32; 3] {
    let mut rng = scenario.family(INIT_STREAM);
    config.torso_velocity.map(|h| uniform(&mut rng, [-h, h]))
}

/// The dynamics of one scenario: scales of mass, friction and actuator torque (1 when off).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DynamicsScales {
    /// Scale of every body's mass.
    pub mass: f32,
    /// Scale of every friction coefficient.
    pub friction: f32,
    /// Scale of every actuator's torque.
    pub strength: f32,
}

impl Default for DynamicsScales {
    fn default() -> Self {
        DynamicsScales {
            mass: 1.0,
            friction: 1.0,
            strength: 1.0,
        }
    }
}

/// Draws a scenario's dynamics scales.
pub fn draw_dynamics(config: &DynamicsConfig, scenario: &Scenario) -> DynamicsScales {
    draw_dynamics_plan(config, scenario).0
}

/// Draws a scenario's dynamics scales and its stratum. With `hard_friction` set, the stratum is
/// the stream's first draw (hard with probability `hard_share`) and picks the range the
/// friction scale comes from; without it the stream is drawn as it always was and the stratum
/// is `None`.
pub fn draw_dynamics_plan(
    config: &DynamicsConfig,
    scenario: &Scenario,
) -> (DynamicsScales, Option<bool>) {
    let mut rng = scenario.family(DYNAMICS_STREAM);
    let hard = config
        .hard_friction
        .map(|_| rng.random_bool(config.hard_share));
    let friction = match (hard, config.hard_friction) {
        (Some(true), Some(hard_friction)) => hard_friction,
        _ => config.friction_scale,
    };
    let scales = DynamicsScales {
        mass: uniform(&mut rng, config.mass_scale),
        friction: uniform(&mut rng, friction),
        strength: uniform(&mut rng, config.strength_scale),
    };
    (scales, hard)
}

/// Everything a scenario draws beyond the joint offsets.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct ScenarioDraw {
    /// The terrain, when the family is on.
    pub terrain: Option<TerrainLayout>,
    /// The pushes (none when the family is off).
    pub pushes: Vec<Push>,
    /// The torso's initial velocity (zero when the family is off).
    pub torso_velocity: [f32; 3],
    /// The dynamics scales (all 1 when the family is off).
    pub dynamics: DynamicsScales,
}

/// The stratum of a scenario: hard or easy by its terrain's draw where the terrain family is
/// on, else by its pushes' draw where the push family declares strata ([`draw_push_plan`]),
/// else by its friction's draw where the dynamics family declares strata
/// ([`draw_dynamics_plan`]), else by its initial torso velocity where the init family is on
/// ([`init_stratum`]); `None` while none is.
pub fn scenario_stratum(config: &ScenarioConfig, scenario: &Scenario) -> Option<Stratum> {
    let stratum = |hard: bool| if hard { Stratum::Hard } else { Stratum::Easy };
    if config.terrain.enabled {
        Some(stratum(draw_terrain(&config.terrain, scenario).hard))
    } else if config.push.has_strata() {
        draw_push_plan(&config.push, scenario).hard.map(stratum)
    } else if config.dynamics.has_strata() {
        draw_dynamics_plan(&config.dynamics, scenario)
            .1
            .map(stratum)
    } else if config.init.enabled {
        init_stratum(&config.init, draw_torso_velocity(&config.init, scenario))
    } else {
        None
    }
}

/// The init family's stratum of a drawn torso velocity: hard when its largest component over
/// that component's half-width, `max_i |v_i| / h_i`, exceeds [`InitConfig::hard_threshold`]. Each
/// `|v_i| / h_i` is uniform on [0, 1] and independent of the others, so the largest of `k` stays
/// below `t` with probability `t^k`: exactly `hard_share` of the scenarios are hard, those
/// furthest from rest along some component. `None` where no component varies.
pub fn init_stratum(config: &InitConfig, velocity: [f32; 3]) -> Option<Stratum> {
    let largest = config
        .torso_velocity
        .iter()
        .zip(velocity)
        .filter(|(h, _)| **h > 0.0)
        .map(|(h, v)| (v.abs() / h) as f64)
        .reduce(f64::max)?;
    Some(if largest > config.hard_threshold() {
        Stratum::Hard
    } else {
        Stratum::Easy
    })
}

/// Draws every family that is on.
pub fn draw_scenario(config: &ScenarioConfig, scenario: &Scenario) -> ScenarioDraw {
    ScenarioDraw {
        terrain: config
            .terrain
            .enabled
            .then(|| draw_terrain(&config.terrain, scenario)),
        pushes: if config.push.enabled {
            draw_pushes(&config.push, scenario)
        } else {
            Vec::new()
        },
        torso_velocity: if config.init.enabled {
            draw_torso_velocity(&config.init, scenario)
        } else {
            [0.0; 3]
        },
        dynamics: if config.dynamics.enabled {
            draw_dynamics(&config.dynamics, scenario)
        } else {
            DynamicsScales::default()
        },
    }
}

/// Everything one scenario seed sets at a reset, as data: what `coachnet scenarios` writes, one
/// JSON object per seed (`seed`, `joint_offsets`, then the draw's fields), so that a scenario's
/// features can be joined to how its episodes went (`predictability --episodes`) without
/// simulating it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ScenarioRecord {
    /// The scenario seed.
    pub seed: u64,
    /// Each actuated joint's initial position, rad, in the robot description's actuator order
    /// (uniform in +/- the reset spread, clipped to the joint's range).
    pub joint_offsets: Vec<f32>,
    /// Its stratum, where a family declares strata (see [`scenario_stratum`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stratum: Option<Stratum>,
    /// What the families drew.
    #[serde(flatten)]
    pub draw: ScenarioDraw,
}

/// Entries the families add to the observation, after Roboschool's.
pub fn extra_observation_dim(config: &ScenarioConfig) -> usize {
    let scan = if config.terrain.enabled {
        config.terrain.scan_rays
    } else {
        0
    };
    let dynamics = if config.dynamics.enabled && config.dynamics.observe {
        3
    } else {
        0
    };
    let push = if config.push.enabled && config.push.observe {
        PUSH_OBSERVATION.len()
    } else {
        0
    };
    scan + dynamics + push
}

/// What the observation shows of the next push with `push.observe`, by entry.
pub const PUSH_OBSERVATION: [&str; 3] = [
    "control steps until the next push / 100",
    "its forward impulse / 10 N·s",
    "its vertical impulse / 10 N·s",
];

/// The observation's entries for the next push due at or after control step `step`
/// ([`PUSH_OBSERVATION`]); zeros once no push is left. `pushes` are in the order of their steps.
pub fn next_push_observation(pushes: &[Push], step: u32) -> [f32; 3] {
    pushes
        .iter()
        .find(|p| p.step >= step)
        .map_or([0.0; 3], |p| {
            [
                (p.step - step) as f32 / 100.0,
                p.impulse.x / 10.0,
                p.impulse.z / 10.0,
            ]
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::envs::locomotion::scenario_config::PushDirection;

    /// The next push's entries count down to its step, give its impulse in tenths of N·s, move
    /// on to the second push after the first, and are zero once none is left.
    #[test]
    fn the_next_push_is_observed_until_it_acts() {
        let pushes = [
            Push {
                step: 10,
                impulse: Vec3::new(5.0, 0.0, -1.0),
            },
            Push {
                step: 30,
                impulse: Vec3::new(-8.0, 0.0, 2.0),
            },
        ];
        assert_eq!(next_push_observation(&pushes, 0), [0.1, 0.5, -0.1]);
        assert_eq!(next_push_observation(&pushes, 10), [0.0, 0.5, -0.1]);
        assert_eq!(next_push_observation(&pushes, 11), [0.19, -0.8, 0.2]);
        assert_eq!(next_push_observation(&pushes, 31), [0.0; 3]);
        assert_eq!(next_push_observation(&[], 0), [0.0; 3]);
    }

    fn block(start: f32, length: f32, height: f32) -> Block {
        Block {
            start,
            length,
            height,
        }
    }

    /// Two blocks by hand: heights at their edges, between and beyond them.
    #[test]
    fn terrain_height_and_scan_by_hand() {
        let layout = TerrainLayout {
            hard: false,
            blocks: vec![block(1.0, 0.5, 0.1), block(2.0, 1.0, 0.25)],
        };
        assert_eq!(terrain_height(&layout, 0.99), 0.0);
        assert_eq!(terrain_height(&layout, 1.0), 0.1);
        assert_eq!(terrain_height(&layout, 1.49), 0.1);
        assert_eq!(terrain_height(&layout, 1.5), 0.0);
        assert_eq!(terrain_height(&layout, 2.5), 0.25);
        assert_eq!(terrain_height(&layout, 3.0), 0.0);
        let config = TerrainConfig {
            scan_rays: 6,
            scan_start: 0.5,
            scan_spacing: 0.5,
            ..TerrainConfig::default()
        };
        // From x = 0.25: points at 0.75, 1.25, 1.75, 2.25, 2.75, 3.25.
        let mut scan = Vec::new();
        height_scan(&layout, &config, 0.25, &mut scan);
        assert_eq!(scan, vec![0.0, 0.1, 0.0, 0.25, 0.25, 0.0]);
        let (center, half) = layout.blocks[1].center_and_half_size();
        assert_eq!(center, Vec3::new(2.5, 0.0, 0.125));
        assert_eq!(half, Vec3::new(0.5, BLOCK_HALF_WIDTH, 0.125));
    }

    #[test]
    fn terrain_draws_stay_in_their_ranges_and_never_overlap() {
        let config = TerrainConfig {
            enabled: true,
            hard_share: 0.3,
            ..TerrainConfig::default()
        };
        let mut hard = 0;
        for seed in 0..2000 {
            let layout = draw_terrain(&config, &Scenario::new(seed));
            assert_eq!(layout, draw_terrain(&config, &Scenario::new(seed)));
            assert_eq!(layout.blocks.len(), config.blocks);
            hard += layout.hard as usize;
            let heights = if layout.hard {
                config.hard_height
            } else {
                config.easy_height
            };
            let first = layout.blocks[0].start;
            assert!((config.first_block[0]..=config.first_block[1]).contains(&first));
            for (k, b) in layout.blocks.iter().enumerate() {
                assert!((config.length[0]..=config.length[1]).contains(&b.length));
                assert!((heights[0]..=heights[1]).contains(&b.height));
                if k > 0 {
                    let previous = layout.blocks[k - 1];
                    let gap = b.start - (previous.start + previous.length);
                    assert!(gap >= config.gap[0] - 1e-4 && gap <= config.gap[1] + 1e-4);
                }
            }
        }
        // 600 expected; 5 standard deviations (20.5) either side.
        assert!((498..=702).contains(&hard), "{hard} hard scenarios of 2000");
    }

    #[test]
    fn push_draws_stay_in_their_ranges() {
        let config = PushConfig {
            enabled: true,
            count: [0, 3],
            step: [10, 50],
            impulse: [2.0, 8.0],
            max_elevation: 0.4,
            ..PushConfig::default()
        };
        let mut counts = [0usize; 4];
        let (mut forward, mut total) = (0, 0);
        for seed in 0..1000 {
            let pushes = draw_pushes(&config, &Scenario::new(seed));
            assert_eq!(pushes, draw_pushes(&config, &Scenario::new(seed)));
            counts[pushes.len()] += 1;
            assert!(pushes.windows(2).all(|w| w[0].step <= w[1].step));
            for p in &pushes {
                assert!((10..=50).contains(&p.step));
                let size = p.impulse.length();
                assert!((2.0 - 1e-4..=8.0 + 1e-4).contains(&size), "{size}");
                assert_eq!(p.impulse.y, 0.0);
                let elevation = (p.impulse.z / size).asin();
                assert!(elevation.abs() <= 0.4 + 1e-4);
                forward += (p.impulse.x > 0.0) as usize;
                total += 1;
            }
        }
        assert!(counts.iter().all(|&c| c > 150), "{counts:?}");
        let share = forward as f64 / total as f64;
        assert!((0.43..=0.57).contains(&share), "{share}");
    }

    /// With `hard_impulse`, the hard stratum holds its share, a hard scenario's pushes take the
    /// hard sizes and an easy one's the others, and the stratum is the push draw's own.
    #[test]
    fn push_strata_hold_their_share_and_pick_the_sizes() {
        let mut config = ScenarioConfig {
            push: PushConfig {
                enabled: true,
                count: [1, 2],
                step: [10, 50],
                impulse: [0.5, 2.0],
                max_elevation: 0.0,
                hard_impulse: Some([10.0, 14.0]),
                hard_share: 0.15,
                ..PushConfig::default()
            },
            ..ScenarioConfig::default()
        };
        let n = 4000;
        let mut hard = 0;
        for seed in 0..n {
            let scenario = Scenario::new(seed);
            let plan = draw_push_plan(&config.push, &scenario);
            let is_hard = plan
                .hard
                .expect("a family with hard_impulse declares strata");
            let want = if is_hard { [10.0, 14.0] } else { [0.5, 2.0] };
            for p in &plan.pushes {
                let size = p.impulse.length();
                assert!((want[0] - 1e-4..=want[1] + 1e-4).contains(&size), "{size}");
            }
            let stratum = scenario_stratum(&config, &scenario);
            assert_eq!(
                stratum,
                Some(if is_hard {
                    Stratum::Hard
                } else {
                    Stratum::Easy
                })
            );
            hard += is_hard as u64;
        }
        // 4000 draws at 0.15: mean 600, sd 22.6; five sd either side.
        assert!((487..=713).contains(&hard), "{hard} hard of {n}");
        // A hard direction turns every hard push backward and leaves the rest as drawn.
        let mut backward = config.clone();
        backward.push.hard_direction = Some(PushDirection::Backward);
        for seed in 0..400 {
            let scenario = Scenario::new(seed);
            let (both, one) = (
                draw_push_plan(&config.push, &scenario),
                draw_push_plan(&backward.push, &scenario),
            );
            assert_eq!(both.hard, one.hard);
            for (a, b) in both.pushes.iter().zip(&one.pushes) {
                assert_eq!((a.step, a.impulse.length()), (b.step, b.impulse.length()));
                if one.hard == Some(true) {
                    assert!(b.impulse.x < 0.0, "{b:?}");
                } else {
                    assert_eq!(a.impulse, b.impulse);
                }
            }
        }
        config.push.hard_impulse = None;
        assert_eq!(scenario_stratum(&config, &Scenario::new(3)), None);
        assert_eq!(draw_push_plan(&config.push, &Scenario::new(3)).hard, None);
    }

    /// By hand: with three varying components and a hard share of 0.25 the threshold is
    /// 0.75^(1/3) = 0.908560; with two (the vertical one fixed) 0.75^(1/2) = 0.866025.
    #[test]
    fn the_init_strata_by_hand() {
        let mut init = InitConfig {
            enabled: true,
            joint_spread: 0.2,
            torso_velocity: [0.5, 0.2, 0.5],
            hard_share: 0.25,
        };
        assert!((init.hard_threshold() - 0.908560).abs() < 1e-6);
        // 0.46 / 0.5 = 0.92 on the forward component alone.
        assert_eq!(init_stratum(&init, [0.46, 0.0, 0.0]), Some(Stratum::Hard));
        // 0.9 of every half-width: near the corner, still inside.
        assert_eq!(
            init_stratum(&init, [-0.45, 0.18, 0.45]),
            Some(Stratum::Easy)
        );
        // -0.19 / 0.2 = 0.95 on the vertical one.
        assert_eq!(init_stratum(&init, [0.0, -0.19, 0.1]), Some(Stratum::Hard));
        init.torso_velocity = [0.5, 0.0, 0.5];
        assert!((init.hard_threshold() - 0.866025).abs() < 1e-6);
        assert_eq!(init_stratum(&init, [0.44, 0.7, 0.0]), Some(Stratum::Hard));
        assert_eq!(init_stratum(&init, [0.43, 0.7, 0.0]), Some(Stratum::Easy));
        init.torso_velocity = [0.0; 3];
        assert_eq!(init_stratum(&init, [0.0; 3]), None);
    }

    /// Over many seeds the hard stratum holds its share, and the strata follow the draws that
    /// the reset uses.
    #[test]
    fn the_init_strata_hold_their_share() {
        let mut config = ScenarioConfig::default();
        config.init.enabled = true;
        config.init.torso_velocity = [0.5, 0.2, 0.5];
        for share in [0.1, 0.25, 0.5] {
            config.init.hard_share = share;
            let n = 20_000;
            let hard = (0..n)
                .filter(|&seed| {
                    scenario_stratum(&config, &Scenario::new(seed)) == Some(Stratum::Hard)
                })
                .count();
            let observed = hard as f64 / n as f64;
            assert!((observed - share).abs() < 0.015, "{share}: {observed}");
        }
    }

    #[test]
    fn init_and_dynamics_draws_stay_in_their_ranges() {
        let init = InitConfig {
            enabled: true,
            joint_spread: 0.3,
            torso_velocity: [0.5, 0.0, 1.0],
            hard_share: 0.25,
        };
        let dynamics = DynamicsConfig {
            enabled: true,
            mass_scale: [0.5, 1.5],
            friction_scale: [0.2, 0.4],
            strength_scale: [1.0, 1.0],
            observe: true,
            ..DynamicsConfig::default()
        };
        let mut max_forward = 0.0f32;
        for seed in 0..1000 {
            let scenario = Scenario::new(seed);
            let v = draw_torso_velocity(&init, &scenario);
            assert!(v[0].abs() <= 0.5 && v[1] == 0.0 && v[2].abs() <= 1.0);
            max_forward = max_forward.max(v[0].abs());
            let d = draw_dynamics(&dynamics, &scenario);
            assert!((0.5..=1.5).contains(&d.mass));
            assert!((0.2..=0.4).contains(&d.friction));
            assert_eq!(d.strength, 1.0);
            assert_eq!(d, draw_dynamics(&dynamics, &scenario));
        }
        assert!(max_forward > 0.45, "the draws fill their range");
    }

    /// With `hard_friction`, the hard stratum holds its share, a hard scenario's friction scale
    /// takes the hard range and an easy one's the other, the mass and strength scales keep their
    /// ranges, and the stratum is the dynamics draw's own. Unset, the family draws as it always
    /// did: the first draw is the mass scale, by hand from the stream.
    #[test]
    fn dynamics_strata_hold_their_share_and_pick_the_friction() {
        let mut config = ScenarioConfig {
            dynamics: DynamicsConfig {
                enabled: true,
                mass_scale: [0.9, 1.1],
                friction_scale: [0.8, 1.2],
                strength_scale: [0.95, 1.05],
                observe: true,
                hard_friction: Some([0.1, 0.2]),
                hard_share: 0.1,
            },
            ..ScenarioConfig::default()
        };
        let n = 4000;
        let mut hard = 0;
        for seed in 0..n {
            let scenario = Scenario::new(seed);
            let (scales, is_hard) = draw_dynamics_plan(&config.dynamics, &scenario);
            let is_hard = is_hard.expect("a family with hard_friction declares strata");
            let want = if is_hard { [0.1, 0.2] } else { [0.8, 1.2] };
            assert!((want[0]..=want[1]).contains(&scales.friction), "{scales:?}");
            assert!((0.9..=1.1).contains(&scales.mass), "{scales:?}");
            assert!((0.95..=1.05).contains(&scales.strength), "{scales:?}");
            assert_eq!(draw_scenario(&config, &scenario).dynamics, scales);
            assert_eq!(
                scenario_stratum(&config, &scenario),
                Some(if is_hard {
                    Stratum::Hard
                } else {
                    Stratum::Easy
                })
            );
            hard += is_hard as u64;
        }
        // 4000 draws at 0.1: mean 400, sd 19.0; five sd either side.
        assert!((305..=495).contains(&hard), "{hard} hard of {n}");
        // Push strata come first where both families declare them.
        config.push.enabled = true;
        config.push.hard_impulse = Some([10.0, 14.0]);
        for seed in 0..50 {
            let scenario = Scenario::new(seed);
            let push_hard = draw_push_plan(&config.push, &scenario).hard.unwrap();
            assert_eq!(
                scenario_stratum(&config, &scenario) == Some(Stratum::Hard),
                push_hard
            );
        }
        config.push.enabled = false;
        config.dynamics.hard_friction = None;
        let scenario = Scenario::new(3);
        assert_eq!(scenario_stratum(&config, &scenario), None);
        let mut rng = scenario.family(DYNAMICS_STREAM);
        let mass = uniform(&mut rng, [0.9, 1.1]);
        assert_eq!(draw_dynamics(&config.dynamics, &scenario).mass, mass);
        assert_eq!(draw_dynamics_plan(&config.dynamics, &scenario).1, None);
    }

    #[test]
    fn families_that_are_off_draw_nothing_and_add_no_observation() {
        let config = ScenarioConfig::default();
        let draw = draw_scenario(&config, &Scenario::new(7));
        assert_eq!(draw, ScenarioDraw::default());
        assert_eq!(draw.dynamics, DynamicsScales::default());
        assert_eq!(extra_observation_dim(&config), 0);
        let mut on = ScenarioConfig::default();
        on.terrain.enabled = true;
        on.dynamics.enabled = true;
        assert_eq!(extra_observation_dim(&on), on.terrain.scan_rays);
        on.dynamics.observe = true;
        assert_eq!(extra_observation_dim(&on), on.terrain.scan_rays + 3);
    }

    /// Turning one family on does not change what another draws.
    #[test]
    fn a_family_draws_the_same_whatever_the_others_do() {
        let mut terrain_only = ScenarioConfig::default();
        terrain_only.terrain.enabled = true;
        let mut all = terrain_only.clone();
        all.push.enabled = true;
        all.init.enabled = true;
        all.dynamics.enabled = true;
        for seed in 0..50 {
            let scenario = Scenario::new(seed);
            assert_eq!(
                draw_scenario(&terrain_only, &scenario).terrain,
                draw_scenario(&all, &scenario).terrain
            );
        }
    }
}
