//! Stage 1 taken from another experiment (`experiment --stage1-from <dir>`): a sweep over
//! stage-2 settings (the keep rule's `mu` ramp, `alpha`, the arms) runs each seed's stage 1
//! once, and every experiment of the sweep starts its arms from the same agents and CoachNets.
//!
//! A seed's stage 1 is taken only where the other experiment ran it to its end with the config
//! this experiment would run it with, up to the keys stage 1 never reads
//! ([`stage1_inputs`]); its run directory, its Table 1 files and its done marker are copied, so
//! the new experiment stands alone and the other can be removed.

use serde_json::Value;
use std::path::Path;

use crate::config::{Config, MuScheduleKind};
use crate::envs::factory::EnvFactory;
use crate::error::{Error, Result};
use crate::experiment::jobs::{JobRecord, stage1_config};
use crate::experiment::plan::{Plan, done_marker, is_done, seed_dir, stage1_id};
use crate::report::first_difference;
use crate::run_dir::{LOCK_FILE, write_atomic};

/// `config` with every key that a stage-1 run never reads set to one fixed value: the keep
/// rule's settings (stage 1 keeps every episode), the arms and the stage-2 budget, learning
/// rate and evaluations, CoachNet's fine-tuning (stage 1 trains it once, at its end), the
/// report's window, the physics threads (results do not depend on them) and Slurm's requests.
pub fn stage1_inputs(config: &Config) -> Config {
    let mut c = config.clone();
    let defaults = Config::default();
    c.sampler.alpha = defaults.sampler.alpha;
    c.sampler.mu0 = defaults.sampler.mu0;
    c.sampler.mu_schedule = MuScheduleKind::Linear;
    c.sampler.mu_ramp_steps = 0;
    c.sampler.mu_ramp_share = 1.0;
    c.sampler.hard_share = defaults.sampler.hard_share;
    c.experiment.arms = Vec::new();
    c.experiment.stage2_steps = 0;
    c.experiment.stage2_learning_rate = 0.0;
    c.experiment.eval_episodes = 0;
    c.experiment.final_window = 0;
    c.coach.finetune_every = 0;
    c.coach.finetune_steps = 0;
    c.physics.threads = 0;
    c.slurm = defaults.slurm;
    c
}

/// Copies into `out` the finished stage 1 of each seed of `plan` that `from` holds with the
/// same stage-1 inputs as `config`, and marks those jobs done. Seeds that `from` does not hold
/// (or has not finished) are left to run here; a seed whose stage 1 ran with other inputs is
/// refused with the first key that differs. Returns the seeds taken.
///
/// Both configs' `[scenario]` sections are compared as `env` reads them, every default written
/// out, so that a key added to a family since the other experiment ran (and absent from its
/// `config.toml`) compares at its default.
pub fn adopt_stage1(
    from: &Path,
    out: &Path,
    config: &Config,
    plan: &Plan,
    env: &EnvFactory,
) -> Result<Vec<u64>> {
    let mut adopted = Vec::new();
    for &seed in &plan.seeds {
        let id = stage1_id(seed);
        if is_done(out, &id) || !is_done(from, &id) {
            continue;
        }
        let theirs_dir = seed_dir(from, seed);
        let mut theirs = Config::load(&theirs_dir.join("stage1").join("config.toml"))?;
        theirs.scenario = env.configure(&theirs)?.1;
        let as_json = |c: &Config| -> Value {
            serde_json::to_value(stage1_inputs(c)).expect("a config serialises")
        };
        let mut ours = stage1_config(config, seed);
        ours.scenario = env.configure(&ours)?.1;
        if let Some(key) = first_difference(&as_json(&ours), &as_json(&theirs)) {
            return Err(Error::InvalidConfig(format!(
                "--stage1-from {}: seed {seed}'s stage 1 ran with another `{key}` than this \
                 experiment's stage 1 would; take stage 1 from an experiment of the same \
                 stage-1 settings, or drop --stage1-from to run it here",
                from.display()
            )));
        }
        let ours_dir = seed_dir(out, seed);
        copy_tree(&theirs_dir.join("stage1"), &ours_dir.join("stage1"))?;
        for file in ["coach_eval.json", "coach_eval.md"] {
            let source = theirs_dir.join(file);
            std::fs::copy(&source, ours_dir.join(file)).map_err(|e| Error::io(&source, e))?;
        }
        let record = JobRecord {
            id: id.clone(),
            seconds: 0.0,
        };
        write_atomic(
            &done_marker(out, &id),
            serde_json::to_string(&record)
                .expect("a job record serialises")
                .as_bytes(),
        )?;
        adopted.push(seed);
    }
    Ok(adopted)
}

/// Copies the directory `from` to `to` (created), every file but a lock.
fn copy_tree(from: &Path, to: &Path) -> Result<()> {
    std::fs::create_dir_all(to).map_err(|e| Error::io(to, e))?;
    for entry in std::fs::read_dir(from).map_err(|e| Error::io(from, e))? {
        let entry = entry.map_err(|e| Error::io(from, e))?;
        let (source, target) = (entry.path(), to.join(entry.file_name()));
        if entry.file_name() == LOCK_FILE {
            continue;
        }
        if source.is_dir() {
            copy_tree(&source, &target)?;
        } else {
            std::fs::copy(&source, &target).map_err(|e| Error::io(&source, e))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::plan::seed_dir;

    /// A finished stage 1 of seed 1 in `from`, run with `config`'s stage 1 written out with
    /// `edit` applied to its TOML.
    fn finished_stage1(from: &Path, config: &Config, edit: impl Fn(&mut toml::Table)) {
        let dir = seed_dir(from, 1);
        std::fs::create_dir_all(dir.join("stage1")).unwrap();
        let mut table: toml::Table =
            toml::from_str(&toml::to_string(&stage1_config(config, 1)).unwrap()).unwrap();
        edit(&mut table);
        std::fs::write(
            dir.join("stage1/config.toml"),
            toml::to_string(&table).unwrap(),
        )
        .unwrap();
        for file in ["coach_eval.json", "coach_eval.md"] {
            std::fs::write(dir.join(file), "{}").unwrap();
        }
        std::fs::create_dir_all(from.join("jobs")).unwrap();
        std::fs::write(done_marker(from, &stage1_id(1)), "{}").unwrap();
    }

    fn scenario_family<'a>(table: &'a mut toml::Table, family: &str) -> &'a mut toml::Table {
        table["scenario"][family].as_table_mut().unwrap()
    }

    /// A stage 1 whose `config.toml` predates a family key (here the init family's
    /// `hard_share`) is taken, the key compared at its default; a family key that differs is
    /// refused by its dotted name.
    #[test]
    fn a_family_key_newer_than_the_other_experiment_compares_at_its_default() {
        let mut config = Config::resolve("hopper-terrain-quick", &[]).unwrap();
        let (env, section, _) = crate::registry::builtin("hopper")
            .unwrap()
            .configure(&config)
            .unwrap();
        // As a run directory's `config.toml` holds it: every family key written out.
        config.scenario = section;
        let plan = Plan {
            seeds: vec![1],
            arms: Vec::new(),
            jobs: Vec::new(),
        };
        let root = tempfile::tempdir().unwrap();
        let (from, out) = (root.path().join("from"), root.path().join("out"));
        finished_stage1(&from, &config, |t| {
            scenario_family(t, "init").remove("hard_share").unwrap();
        });
        std::fs::create_dir_all(out.join("jobs")).unwrap();
        assert_eq!(
            adopt_stage1(&from, &out, &config, &plan, &env).unwrap(),
            vec![1]
        );
        assert!(is_done(&out, &stage1_id(1)));

        let (from, out) = (root.path().join("from2"), root.path().join("out2"));
        finished_stage1(&from, &config, |t| {
            scenario_family(t, "terrain").insert("blocks".into(), toml::Value::Integer(5));
        });
        std::fs::create_dir_all(out.join("jobs")).unwrap();
        let refused = adopt_stage1(&from, &out, &config, &plan, &env)
            .unwrap_err()
            .to_string();
        assert!(refused.contains("`scenario.terrain.blocks`"), "{refused}");
    }

    /// The keep rule, the arms and stage 2's settings do not change stage 1's inputs; the
    /// stage-1 budget, CoachNet's horizon and the prefix length do.
    #[test]
    fn stage1_inputs_leave_out_only_what_stage_1_never_reads() {
        let base = Config::resolve("smoke", &[]).unwrap();
        let inputs = |overrides: &[&str]| {
            let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
            stage1_inputs(&Config::resolve("smoke", &overrides).unwrap())
        };
        let same = inputs(&[
            "sampler.alpha=3.0",
            "sampler.mu_ramp_share=0.25",
            "sampler.mu0=0.3",
            "experiment.stage2_steps=4096",
            "experiment.arms=[\"vmc\",\"oracle\"]",
            "coach.finetune_every=4096",
            "physics.threads=1",
        ]);
        assert_eq!(same, stage1_inputs(&base));
        for changed in [
            "experiment.stage1_max_steps=40960",
            "coach.horizon=40",
            "sampler.prefix_len=4",
            "coach.label_action=\"mean\"",
            "experiment.coach_eval_episodes=12",
        ] {
            assert_ne!(inputs(&[changed]), stage1_inputs(&base), "{changed}");
        }
    }
}
