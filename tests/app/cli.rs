//! The `coachnet` binary: config errors come before anything is written; eval prints JSON.

use crate::support::{coachnet, temp_dir};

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
