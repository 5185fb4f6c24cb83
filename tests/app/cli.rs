//! The `coachnet` binary: config errors come before anything is written; eval prints JSON.

use crate::support::{coachnet, fails_saying, read_json, temp_dir};

/// Fails with the command's stderr unless it exited with status 0.
fn assert_succeeded(res: &std::process::Output) {
    assert!(
        res.status.success(),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
}

#[test]
fn bad_config_keys_and_values_fail_before_writing() {
    let out = temp_dir("cli-bad");
    let o = out.to_str().unwrap();
    let res = coachnet(&[
        "train",
        "--config",
        "smoke",
        "--out",
        o,
        "--set",
        "ppo.lerning_rate=0.1",
    ]);
    assert!(!res.status.success());
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert!(
        stderr.contains("ppo.lerning_rate") && stderr.contains("learning_rate"),
        "{stderr}"
    );
    assert!(!out.exists(), "nothing may be written for a bad config");

    let res = coachnet(&[
        "train",
        "--config",
        "smoke",
        "--out",
        o,
        "--set",
        "n_envs=100000",
    ]);
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert!(
        !res.status.success() && stderr.contains("n_envs") && stderr.contains("1..=4096"),
        "{stderr}"
    );
    assert!(!out.exists());

    let res = coachnet(&["train", "--config", "no-such-preset", "--out", o]);
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert!(
        !res.status.success() && stderr.contains("cartpole"),
        "{stderr}"
    );
}

#[test]
fn train_then_eval_prints_the_eval_object() {
    let out = temp_dir("cli-train");
    let o = out.to_str().unwrap();
    let res = coachnet(&[
        "train",
        "--config",
        "smoke",
        "--out",
        o,
        "--quiet",
        "--set",
        "total_steps=1024",
    ]);
    assert_succeeded(&res);
    let res = coachnet(&[
        "eval",
        "--checkpoint",
        o,
        "--episodes",
        "4",
        "--seed-start",
        "10",
    ]);
    assert_succeeded(&res);
    let eval: serde_json::Value = serde_json::from_slice(&res.stdout).expect("JSON on stdout");
    assert_eq!(eval["episodes"], 4);
    for key in ["failures", "mean_return", "std_return", "mean_length"] {
        assert!(eval.get(key).is_some(), "eval lacks {key}");
    }
    // The predictability diagnostic prints its JSON, and refuses one episode per scenario.
    let res = coachnet(&[
        "predictability",
        "--checkpoint",
        o,
        "--seeds",
        "1..4",
        "--repeats",
        "2",
    ]);
    assert_succeeded(&res);
    let report: serde_json::Value = serde_json::from_slice(&res.stdout).expect("JSON on stdout");
    assert_eq!(report["scenarios"].as_array().unwrap().len(), 3);
    let res = coachnet(&["predictability", "--checkpoint", o, "--repeats", "1"]);
    assert!(!res.status.success());
    assert!(
        String::from_utf8_lossy(&res.stderr).contains("--repeats"),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
}

/// A binary of one's own: `coachnet::cli` with a registry that holds only the user's
/// environment (here CartPole at 8 substeps, registered under its own name).
#[test]
fn a_binary_of_ones_own_gets_every_subcommand_for_its_environments() {
    use coachnet::envs::cartpole::CartPole;
    use coachnet::prelude::{EnvFactory, EnvRegistry};
    let own = EnvRegistry::empty().with(EnvFactory::environment(CartPole { substeps: 8 }));
    let out = temp_dir("cli-own");
    let o = out.to_str().unwrap();
    let run = |registry: &EnvRegistry, args: &[&str]| {
        coachnet::cli::run_args(
            std::iter::once("my-binary").chain(args.iter().copied()),
            registry,
        )
    };
    run(
        &own,
        &[
            "train",
            "--config",
            "smoke",
            "--quiet",
            "--out",
            o,
            "--set",
            "total_steps=1024",
        ],
    )
    .expect("train on the registered environment");
    run(&own, &["eval", "--checkpoint", o, "--episodes", "2"]).expect("eval its checkpoint");
    run(
        &own,
        &[
            "bench", "--env", "cartpole", "--n-envs", "2", "--steps", "200",
        ],
    )
    .expect("bench it");
    // A registry without it: the checkpoint names an environment nobody registered.
    let err = run(
        &EnvRegistry::empty(),
        &["eval", "--checkpoint", o, "--episodes", "2"],
    )
    .expect_err("an unregistered environment");
    let text = format!("{err:#}");
    assert!(text.contains("cartpole"), "{text}");
    let err = run(
        &own,
        &["train", "--config", "hopper", "--out", &format!("{o}-2")],
    )
    .expect_err("hopper is not registered in this binary");
    assert!(format!("{err:#}").contains("hopper"), "{err:#}");
}

/// `train --evaluate-checkpoints` writes one held-out evaluation per checkpoint (the start
/// included), and `curves` draws them by environment with a reference line and tabulates the
/// last common checkpoint; a run without evaluations and a reference for an absent
/// environment are errors that say what to do.
#[test]
fn curves_draw_the_checkpoint_evaluations_of_training_runs() {
    let root = temp_dir("cli-curves");
    std::fs::create_dir_all(&*root).unwrap();
    let run = |seed: &str, evaluate: bool| {
        let dir = root.join(format!("smoke-{seed}-{evaluate}"));
        let mut args = vec![
            "train",
            "--config",
            "smoke",
            "--out",
            dir.to_str().unwrap(),
            "--quiet",
            "--set",
            "total_steps=1024",
            "--set",
            "checkpoint.every_steps=512",
            "--set",
            "eval.episodes=4",
        ];
        args.push("--set");
        let seed_key = format!("seed={seed}");
        args.push(&seed_key);
        if evaluate {
            args.push("--evaluate-checkpoints");
        }
        assert_succeeded(&coachnet(&args));
        dir
    };
    let (a, b, plain) = (run("1", true), run("2", true), run("3", false));
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(a.join("evaluations.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let steps: Vec<u64> = lines
        .iter()
        .map(|l| l["env_steps"].as_u64().unwrap())
        .collect();
    assert_eq!(steps, [0, 512, 1024]);
    assert_eq!(lines[2]["eval"]["episodes"], 4);

    let out = root.join("curves");
    let res = coachnet(&[
        "curves",
        a.to_str().unwrap(),
        b.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--reference",
        "cartpole=500:CartPole's limit",
    ]);
    assert_succeeded(&res);
    let report: serde_json::Value = read_json(&out.join("curves.json"));
    let env = &report["envs"][0];
    assert_eq!(env["env"], "cartpole");
    assert_eq!(env["seeds"], serde_json::json!([1, 2]));
    assert_eq!(env["steps"], serde_json::json!([0, 512, 1024]));
    let last_return = |dir: &std::path::Path| -> f64 {
        let text = std::fs::read_to_string(dir.join("evaluations.jsonl")).unwrap();
        let last: serde_json::Value = serde_json::from_str(text.lines().last().unwrap()).unwrap();
        last["eval"]["mean_return"].as_f64().unwrap()
    };
    let mean = (last_return(&a) + last_return(&b)) / 2.0;
    assert_eq!(env["mean"][2].as_f64().unwrap(), mean);
    let md = std::fs::read_to_string(out.join("curves.md")).unwrap();
    assert!(
        md.contains(&format!("| **cartpole** | mean | 1024 | **{mean:.1}** |")),
        "{md}"
    );
    assert!(
        md.contains("| cartpole | CartPole's limit | 500.0 |"),
        "{md}"
    );
    let svg = std::fs::read_to_string(out.join("learning_curves.svg")).unwrap();
    assert!(svg.contains("CartPole&apos;s limit") || svg.contains("CartPole's limit"));

    let res = coachnet(&[
        "curves",
        plain.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!res.status.success());
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert!(stderr.contains("--evaluate-checkpoints"), "{stderr}");
    let res = coachnet(&[
        "curves",
        a.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--reference",
        "hopper=2575",
    ]);
    assert!(!res.status.success());
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert!(
        stderr.contains("reference for `hopper`, but the runs are of cartpole"),
        "{stderr}"
    );
    let res = coachnet(&[
        "curves",
        a.to_str().unwrap(),
        "--out",
        "x",
        "--reference",
        "2575",
    ]);
    assert!(!res.status.success());
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert!(stderr.contains("ENV=RETURN"), "{stderr}");
    let nowhere = root.join("nowhere");
    let res = coachnet(&[
        "curves",
        nowhere.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!res.status.success());
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert!(stderr.contains("is not a run directory"), "{stderr}");
}

/// A policy exported from a checkpoint (here with the time feature and observation
/// normalisation) and imported back evaluates exactly as the checkpoint does, and its step
/// trace accounts for every step and reward of that evaluation; a policy file for
/// another environment, with the wrong input width, or that is not a policy file at all, is
/// refused before anything is written.
#[test]
fn an_exported_policy_imports_back_and_evaluates_the_same() {
    let dir = temp_dir("cli-policy");
    std::fs::create_dir_all(&*dir).unwrap();
    let run = dir.join("run");
    let res = coachnet(&[
        "train",
        "--config",
        "smoke",
        "--out",
        run.to_str().unwrap(),
        "--quiet",
        "--set",
        "total_steps=1024",
        "--set",
        "policy.time_feature=true",
    ]);
    assert_succeeded(&res);
    let file = dir.join("policy.json");
    let res = coachnet(&[
        "export",
        "--checkpoint",
        run.to_str().unwrap(),
        "--out",
        file.to_str().unwrap(),
    ]);
    assert_succeeded(&res);
    let policy: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&file).unwrap()).expect("a JSON policy file");
    assert_eq!(policy["env"], "cartpole");
    assert_eq!(policy["time_feature"], true);
    // CartPole's 4 observations and the time feature in, one action out.
    let actor = policy["actor"].as_array().unwrap();
    assert_eq!(actor[0]["weight"][0].as_array().unwrap().len(), 5);
    assert_eq!(actor.last().unwrap()["bias"].as_array().unwrap().len(), 1);
    assert_eq!(
        policy["observation_normalization"]["mean"]
            .as_array()
            .unwrap()
            .len(),
        5
    );

    let imported = dir.join("imported");
    let res = coachnet(&[
        "import",
        file.to_str().unwrap(),
        "--config",
        "smoke",
        "--out",
        imported.to_str().unwrap(),
    ]);
    assert_succeeded(&res);
    let eval = |checkpoint: &std::path::Path| {
        let res = coachnet(&[
            "eval",
            "--checkpoint",
            checkpoint.to_str().unwrap(),
            "--episodes",
            "6",
            "--seed-start",
            "10",
        ]);
        assert_succeeded(&res);
        serde_json::from_slice::<serde_json::Value>(&res.stdout).expect("JSON on stdout")
    };
    let original = eval(&run);
    assert!(original["mean_length"].as_f64().unwrap() > 0.0);
    assert_eq!(eval(&imported), original);

    // The step trace of the same evaluation: one line per step, steps numbered from 0 in each
    // episode, the last one ending it, and rewards that add up to the mean return.
    let trace = dir.join("trace.jsonl");
    let res = coachnet(&[
        "eval",
        "--checkpoint",
        imported.to_str().unwrap(),
        "--episodes",
        "6",
        "--seed-start",
        "10",
        "--trace",
        trace.to_str().unwrap(),
    ]);
    assert_succeeded(&res);
    let traced: serde_json::Value = serde_json::from_slice(&res.stdout).unwrap();
    assert_eq!(traced, original);
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(&trace)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect();
    let mean_length = original["mean_length"].as_f64().unwrap();
    assert_eq!(lines.len() as f64, mean_length * 6.0);
    let mut reward_sum = 0.0;
    for seed in 10..16u64 {
        let steps: Vec<_> = lines.iter().filter(|l| l["seed"] == seed).collect();
        assert!(!steps.is_empty(), "seed {seed} has no steps");
        for (t, line) in steps.iter().enumerate() {
            assert_eq!(line["step"], t as u64);
            assert_eq!(line["observation"].as_array().unwrap().len(), 4);
            assert_eq!(line["action"].as_array().unwrap().len(), 1);
            let a = line["action"][0].as_f64().unwrap();
            assert!((-1.0..=1.0).contains(&a));
            assert_eq!(
                line["end"].is_null(),
                t + 1 < steps.len(),
                "seed {seed} step {t}"
            );
            reward_sum += line["reward"].as_f64().unwrap();
        }
    }
    let mean_return = original["mean_return"].as_f64().unwrap();
    assert!((reward_sum / 6.0 - mean_return).abs() < 1e-3 * mean_return.abs().max(1.0));

    let refused = |text: String, expect: &str| {
        let bad = dir.join("bad.json");
        std::fs::write(&bad, text).unwrap();
        let out = dir.join("refused");
        let res = coachnet(&[
            "import",
            bad.to_str().unwrap(),
            "--config",
            "smoke",
            "--out",
            out.to_str().unwrap(),
        ]);
        let stderr = String::from_utf8_lossy(&res.stderr);
        assert!(!res.status.success() && stderr.contains(expect), "{stderr}");
        assert!(!out.exists());
    };
    let mut other_env = policy.clone();
    other_env["env"] = "hopper".into();
    refused(
        other_env.to_string(),
        "is for `hopper`, but the config is for `cartpole`",
    );
    let mut no_time = policy.clone();
    no_time["time_feature"] = false.into();
    refused(no_time.to_string(), "5 inputs, expected 4");
    refused("{\"env\": \"cartpole\"".into(), "not a policy file");
}

/// `scenarios` prints one JSON line per seed, in the seeds' order, the same on every call, with
/// the families of the config (none on the paper's reset), CartPole's initial state, and refuses
/// a family on an env that takes none.
#[test]
fn scenarios_prints_each_seeds_draws_as_a_json_line() {
    let lines = |config: &str, seeds: &str| -> Vec<serde_json::Value> {
        let res = coachnet(&["scenarios", "--config", config, "--seeds", seeds]);
        assert_succeeded(&res);
        String::from_utf8(res.stdout)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    };
    let terrain = lines("hopper-terrain", "7000000..7000003,5");
    let seeds: Vec<u64> = terrain
        .iter()
        .map(|r| r["seed"].as_u64().unwrap())
        .collect();
    assert_eq!(seeds, [7000000, 7000001, 7000002, 5]);
    assert_eq!(terrain, lines("hopper-terrain", "7000000..7000003,5"));
    for record in &terrain {
        let blocks = record["terrain"]["blocks"].as_array().unwrap();
        assert_eq!(blocks.len(), 6, "{record}");
        let hard = record["terrain"]["hard"].as_bool().unwrap();
        for block in blocks {
            let h = block["height"].as_f64().unwrap();
            let (lo, hi) = if hard { (0.10, 0.20) } else { (0.01, 0.04) };
            assert!(h >= lo - 1e-6 && h <= hi + 1e-6, "{record}");
        }
        assert_eq!(record["joint_offsets"].as_array().unwrap().len(), 3);
    }
    let paper = lines("hopper", "7000000");
    assert!(paper[0]["terrain"].is_null() && paper[0]["pushes"] == serde_json::json!([]));
    // The joint offsets do not depend on the families: the same seed, the same reset.
    assert_eq!(paper[0]["joint_offsets"], terrain[0]["joint_offsets"]);
    // CartPole describes its initial state, Gymnasium's ±0.05 on each of its four variables.
    let cartpole = lines("smoke", "1..4");
    assert_eq!(cartpole.len(), 3);
    for record in &cartpole {
        let state = record["state"].as_array().unwrap();
        assert_eq!(state.len(), 4, "{record}");
        assert!(
            state
                .iter()
                .all(|x| x.as_f64().unwrap().abs() <= 0.05 + 1e-7),
            "{record}"
        );
    }
    assert_ne!(cartpole[0]["state"], cartpole[1]["state"]);
    // A `[scenario]` family on an env that takes none is refused, with what to fix.
    let res = coachnet(&[
        "scenarios",
        "--config",
        "smoke",
        "--seeds",
        "1",
        "--set",
        "scenario.terrain.enabled=true",
    ]);
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert!(
        !res.status.success() && stderr.contains("cartpole") && stderr.contains("locomotion"),
        "{stderr}"
    );
}

/// `bench --env ant --robot <file>` steps a user's MJCF file (Gymnasium's `ant.xml`, a free
/// torso on eight hinges) under random actions and reports it; a file it cannot read is an
/// error that names the file and what to fix, and `--robot` needs `--env`.
#[test]
fn bench_runs_a_robot_file_of_ones_own() {
    let res = coachnet(&[
        "bench",
        "--env",
        "ant",
        "--robot",
        "assets/robots/ant.xml",
        "--n-envs",
        "2",
        "--steps",
        "400",
        "--json",
    ]);
    assert_succeeded(&res);
    let report: serde_json::Value = serde_json::from_slice(&res.stdout).unwrap();
    assert_eq!(report["env"], "ant");
    assert_eq!(report["env_steps"], 400);
    assert!(report["env_steps_per_second"].as_f64().unwrap() > 0.0);
    let dir = temp_dir("bench-robot");
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.xml");
    let text = std::fs::read_to_string("assets/robots/ant.xml")
        .unwrap()
        .replacen("type=\"sphere\"", "type=\"ellipsoid\"", 1);
    std::fs::write(&bad, text).unwrap();
    let path = bad.display().to_string();
    let res = coachnet(&["bench", "--env", "ant", "--robot", &path, "--steps", "10"]);
    fails_saying(&res, &["bad.xml", "`ellipsoid` geom"]);
    let res = coachnet(&["bench", "--robot", &path]);
    fails_saying(&res, &["--env"]);
    // PyBullet's Hopper sets MuJoCo's soft-constraint parameters: refused with the key that
    // loads it, which `--set` gives `bench --env`; a key outside `env.` is refused there.
    let pybullet = "assets/robots/reference/pybullet/hopper.xml";
    let res = coachnet(&[
        "bench", "--env", "hopper", "--robot", pybullet, "--steps", "10",
    ]);
    fails_saying(&res, &["hopper.xml", "solimp", "env.mjcf_soft_constraints"]);
    let res = coachnet(&[
        "bench",
        "--env",
        "hopper",
        "--robot",
        pybullet,
        "--set",
        "env.mjcf_soft_constraints=ignore",
        "--n-envs",
        "2",
        "--steps",
        "200",
        "--json",
    ]);
    assert_succeeded(&res);
    let res = coachnet(&["bench", "--env", "hopper", "--set", "ppo.n_epochs=2"]);
    fails_saying(&res, &["ppo.n_epochs", "env.*"]);
}
