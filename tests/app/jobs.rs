//! An experiment as jobs: run in one process or several, killed and continued, interrupted,
//! reported part-way, and run job by job. Each gives the figures of one uninterrupted run.

use serde_json::Value;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use crate::experiment::experiment;
use crate::support::{
    coachnet, copy_tree, read_json, report_figures, run_metrics, smoke_experiment_args, spawn,
    succeeds, temp_dir,
};

/// Sends SIGINT to `target` (a pid, or `-pgid` for a process group), as Ctrl-C does, and
/// waits for `child`: whether it succeeded, and its stderr.
fn interrupt(child: Child, target: &str) -> (bool, String) {
    let sent = Command::new("kill")
        .args(["-INT", "--", target])
        .status()
        .unwrap();
    assert!(sent.success());
    let output = child.wait_with_output().unwrap();
    (
        output.status.success(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

/// Waits until `ready(path)` holds, failing if the child ends first or after 300 s.
pub(crate) fn wait_until(path: &Path, child: &mut Child, ready: impl Fn(&Path) -> bool) {
    let start = Instant::now();
    while !ready(path) {
        assert!(
            child.try_wait().unwrap().is_none(),
            "ended before {} was ready",
            path.display()
        );
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "{}",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Waits until `path` exists (or the child has ended).
pub(crate) fn wait_for(path: &Path, child: &mut Child) {
    wait_until(path, child, Path::exists);
}

/// Waits until `path` holds at least one whole line, as `metrics.jsonl` does once a run has
/// made its first update.
fn wait_for_line(path: &Path, child: &mut Child) {
    wait_until(path, child, |p| {
        std::fs::read(p).is_ok_and(|bytes| bytes.contains(&b'\n'))
    });
}

#[test]
fn a_run_by_jobs_in_two_processes_gives_the_figures_of_one_process() {
    let out = temp_dir("jobs-two");
    succeeds(&smoke_experiment_args(&out, &["--jobs", "2"]));
    assert_eq!(report_figures(&out), report_figures(experiment()));
    for id in ["stage1-seed-1", "random-seed-2", "report"] {
        assert!(
            out.join(format!("jobs/{id}.log")).is_file(),
            "a log per job: {id}"
        );
        assert!(out.join(format!("jobs/{id}.done.json")).is_file());
    }
}

/// Starts `args`, waits for `path` (a resume point being written) and kills the process with
/// SIGKILL, as an out-of-memory killer or a cluster's preemption would.
fn kill_after(args: &[&str], path: &Path) {
    let mut child = spawn(args);
    wait_for(path, &mut child);
    child.kill().unwrap();
    child.wait().unwrap();
}

#[test]
fn a_killed_experiment_continues_from_its_resume_point_to_the_figures_of_an_uninterrupted_one() {
    let out = temp_dir("jobs-killed");
    // Killed in the middle of seed 2's stage 1, once it has written a resume point: seed 1's
    // stage 1 has finished, seed 2's is part-way.
    let mut child = spawn(&smoke_experiment_args(&out, &[]));
    wait_for(&out.join("jobs/stage1-seed-1.done.json"), &mut child);
    wait_for(&out.join("seed-2/stage1/resume/state.cbor"), &mut child);
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!out.join("jobs/stage1-seed-2.done.json").exists());
    assert!(!out.join("report").exists());
    let stderr = succeeds(&smoke_experiment_args(&out, &[]));
    assert!(
        stderr.contains("job stage1-seed-1: finished before"),
        "{stderr}"
    );
    assert!(
        stderr.contains("seed-2/stage1: resuming at"),
        "the killed job goes on from its resume point: {stderr}"
    );
    assert_eq!(report_figures(&out), report_figures(experiment()));
    let stage1 = |root: &Path| run_metrics(&root.join("seed-2/stage1"));
    assert_eq!(stage1(&out), stage1(experiment()), "update for update");
    assert!(
        !out.join("seed-2/stage1/resume").exists(),
        "a finished run keeps no resume point"
    );
}

#[test]
fn killed_arms_resume_to_the_evaluations_of_uninterrupted_ones_and_a_corrupt_point_is_named() {
    let whole = temp_dir("jobs-arms-whole");
    let killed = temp_dir("jobs-arms-killed");
    let set = [
        "--set",
        "experiment.stage2_steps=12000",
        "--set",
        "experiment.checkpoint_every=2000",
        "--set",
        r#"experiment.arms=["vmc", "adv", "plr"]"#,
        // gSDE's exploration matrices are part of what a resume puts back.
        "--set",
        "policy.gsde=true",
        "--set",
        "policy.gsde_resample_every=4",
    ];
    let args = |out: &Path, extra: &[&str]| -> Vec<String> {
        let mut args: Vec<String> = smoke_experiment_args(out, extra)
            .into_iter()
            .map(str::to_string)
            .collect();
        args[4] = "1".into();
        args.extend(set.iter().map(|s| s.to_string()));
        args
    };
    let run = |args: &[String]| {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        succeeds(&args)
    };
    run(&args(&whole, &["--plan"]));
    let dir = whole.to_str().unwrap();
    succeeds(&["job", dir, "stage1-seed-1", "--quiet"]);
    copy_tree(Path::new(dir), &killed);
    let job = |root: &Path, id: &str| -> Vec<String> {
        ["job", root.to_str().unwrap(), id, "--quiet"]
            .map(str::to_string)
            .to_vec()
    };
    // Stage 1 as if killed after its training, in CoachNet's evaluation: the job goes on from
    // the finished run instead of training again.
    let stage1 = killed.join("seed-1/stage1");
    let trained = std::fs::metadata(stage1.join("summary.json"))
        .unwrap()
        .modified()
        .unwrap();
    std::fs::remove_file(killed.join("jobs/stage1-seed-1.done.json")).unwrap();
    std::fs::remove_file(killed.join("seed-1/coach_eval.json")).unwrap();
    let stderr = run(&job(&killed, "stage1-seed-1"));
    assert!(!stderr.contains("resuming"), "{stderr}");
    let modified = std::fs::metadata(stage1.join("summary.json"))
        .unwrap()
        .modified()
        .unwrap();
    assert_eq!(modified, trained, "stage 1 did not train again");
    let pooled = |root: &Path| -> Value {
        let text = std::fs::read_to_string(root.join("seed-1/coach_eval.json")).unwrap();
        serde_json::from_str::<Value>(&text).unwrap()["pooled"].clone()
    };
    assert_eq!(pooled(&killed), pooled(&whole));
    for arm in ["adv", "plr"] {
        let id = format!("{arm}-seed-1");
        run(&job(&whole, &id));
        let args = job(&killed, &id);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        kill_after(
            &args,
            &killed.join(format!("seed-1/{arm}/resume/state.cbor")),
        );
        assert!(!killed.join(format!("jobs/{id}.done.json")).exists());
        let stderr = succeeds(&args);
        assert!(stderr.contains("resuming at"), "{stderr}");
        let run_dir = |root: &Path| root.join(format!("seed-1/{arm}"));
        assert_eq!(
            std::fs::read(run_dir(&killed).join("evaluations.jsonl")).unwrap(),
            std::fs::read(run_dir(&whole).join("evaluations.jsonl")).unwrap(),
            "{arm}: every checkpoint's evaluation, byte for byte"
        );
        assert_eq!(
            run_metrics(&run_dir(&killed)),
            run_metrics(&run_dir(&whole)),
            "{arm}"
        );
    }
    // A resume point that cannot be read is an error that names it and says what to do; once
    // it is removed, the job runs again from its start.
    let args = job(&killed, "vmc-seed-1");
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let point = killed.join("seed-1/vmc/resume");
    kill_after(&args, &point.join("state.cbor"));
    std::fs::write(point.join("state.cbor"), b"not a resume point").unwrap();
    let res = coachnet(&args);
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert!(!res.status.success());
    assert!(
        stderr.contains("state.cbor") && stderr.contains("corrupt") && stderr.contains("remove"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&point).unwrap();
    succeeds(&args);
    run(&job(&whole, "vmc-seed-1"));
    let evaluations = |root: &Path| std::fs::read(root.join("seed-1/vmc/evaluations.jsonl"));
    assert_eq!(evaluations(&killed).unwrap(), evaluations(&whole).unwrap());
}

#[test]
fn a_job_stopped_before_its_first_step_starts_again_from_its_beginning() {
    use std::os::unix::process::CommandExt;
    let stopped = temp_dir("jobs-stopped-at-start");
    let whole = temp_dir("jobs-stopped-at-start-whole");
    // A long held-out evaluation at step 0, so that Ctrl-C lands before the first step.
    let mut plan = smoke_experiment_args(&stopped, &["--plan"]);
    plan[4] = "1";
    plan.extend([
        "--set",
        "experiment.eval_episodes=100",
        "--set",
        r#"experiment.arms=["vmc"]"#,
    ]);
    succeeds(&plan);
    let dir = stopped.to_str().unwrap();
    succeeds(&["job", dir, "stage1-seed-1", "--quiet"]);
    copy_tree(Path::new(dir), &whole);
    let mut child = Command::new(env!("CARGO_BIN_EXE_coachnet"))
        .args(["job", dir, "vmc-seed-1", "--quiet"])
        .process_group(0)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for(&stopped.join("seed-1/vmc/config.toml"), &mut child);
    let pid = child.id().to_string();
    let (succeeded, stderr) = interrupt(child, &pid);
    assert!(!succeeded);
    assert!(
        stderr.contains("at 0 of 3000") && stderr.contains("starts again from its beginning"),
        "{stderr}"
    );
    assert!(resume_point_absent(&stopped.join("seed-1/vmc")));
    let stderr = succeeds(&["job", dir, "vmc-seed-1", "--quiet"]);
    assert!(!stderr.contains("resuming"), "{stderr}");
    succeeds(&["job", whole.to_str().unwrap(), "vmc-seed-1", "--quiet"]);
    let evaluations = |root: &Path| std::fs::read(root.join("seed-1/vmc/evaluations.jsonl"));
    assert_eq!(evaluations(&stopped).unwrap(), evaluations(&whole).unwrap());
}

/// Whether `run` holds no resume point under any of its names.
fn resume_point_absent(run: &Path) -> bool {
    ["resume", "resume.new", "resume.old"]
        .iter()
        .all(|name| !run.join(name).exists())
}

#[test]
fn ctrl_c_stops_between_steps_says_how_to_go_on_and_the_report_names_what_is_missing() {
    let out = temp_dir("jobs-interrupted");
    let mut child = spawn(&smoke_experiment_args(&out, &[]));
    wait_for(&out.join("jobs/stage1-seed-1.done.json"), &mut child);
    // Once seed 2's stage 1 has logged an update it has taken steps, so the stop leaves a
    // resume point however late the signal lands on a busy machine.
    wait_for_line(&out.join("seed-2/stage1/metrics.jsonl"), &mut child);
    let pid = child.id().to_string();
    let (succeeded, stderr) = interrupt(child, &pid);
    assert!(!succeeded);
    assert!(
        stderr.contains("run the same command again to continue"),
        "{stderr}"
    );
    // Stopped in seed 2's stage 1, which leaves a resume point where it stopped.
    assert!(
        stderr.contains("a resume point was written there"),
        "{stderr}"
    );
    let dir = out.to_str().unwrap();
    // Seed 1's stage 1 alone: nothing to compare yet.
    let res = coachnet(&["report", dir]);
    assert!(!res.status.success());
    assert!(String::from_utf8_lossy(&res.stderr).contains("nothing to report"));
    // Seed 1's VMC and ADV by hand, then a partial report.
    for id in ["vmc-seed-1", "adv-seed-1"] {
        succeeds(&["job", dir, id, "--quiet"]);
    }
    let stderr = succeeds(&["report", dir]);
    assert!(stderr.contains("have not finished"), "{stderr}");
    let md = std::fs::read_to_string(out.join("report/report.md")).unwrap();
    assert!(
        md.contains("**Partial report.**") && md.contains("stage1-seed-2"),
        "{md}"
    );
    let summary = report_figures(&out);
    assert_eq!(summary["arms"], serde_json::json!(["vmc", "adv"]));
    // The cost, in wall and CPU time: each job ran in a process of its own.
    let full = read_json(&out.join("report/summary.json"));
    let cpu = full["per_arm"]["adv"]["cpu_seconds"].as_f64().unwrap();
    assert!(
        cpu > 0.0 && full["per_arm"]["vmc"]["cpu_over_vmc"] == 1.0,
        "{full}"
    );
    assert!(
        md.contains("| arm | wall s | over VMC | CPU s | over VMC |"),
        "{md}"
    );
    // Seed 2's stage 1 goes on from where Ctrl-C stopped it, to an uninterrupted run's updates.
    let stderr = succeeds(&["job", dir, "stage1-seed-2", "--quiet"]);
    assert!(stderr.contains("resuming at"), "{stderr}");
    let stage1 = |root: &Path| run_metrics(&root.join("seed-2/stage1"));
    assert_eq!(stage1(&out), stage1(experiment()));
    // Its CPU time was kept at the stop and carried over it.
    let resumed = read_json(&out.join("seed-2/stage1/summary.json"));
    assert!(
        resumed["cpu_seconds"].as_f64().is_some_and(|c| c > 0.0),
        "{resumed}"
    );
}

#[test]
fn a_plan_runs_nothing_and_its_jobs_run_only_in_order() {
    let out = temp_dir("jobs-plan");
    let stderr = succeeds(&smoke_experiment_args(&out, &["--plan"]));
    assert!(stderr.contains("plan of 13 jobs"), "{stderr}");
    let plan: Value = read_json(&out.join("plan.json"));
    assert_eq!(plan["jobs"].as_array().unwrap().len(), 13);
    assert!(!out.join("seed-1").exists(), "nothing ran");
    let dir = out.to_str().unwrap();
    let res = coachnet(&["job", dir, "adv-seed-1"]);
    assert!(!res.status.success());
    assert!(
        String::from_utf8_lossy(&res.stderr).contains("waits for `stage1-seed-1`"),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let res = coachnet(&["job", dir, "adv-seed-9"]);
    assert!(String::from_utf8_lossy(&res.stderr).contains("the plan has no job `adv-seed-9`"));
    // The same directory with another config or other seeds is refused, and left as it was.
    let res = coachnet(&smoke_experiment_args(&out, &["--set", "seed=5"]));
    assert!(String::from_utf8_lossy(&res.stderr).contains("another config"));
    let mut other_seeds = smoke_experiment_args(&out, &[]);
    other_seeds[4] = "1,3";
    let res = coachnet(&other_seeds);
    assert!(String::from_utf8_lossy(&res.stderr).contains("continue it with the same --seeds"));
    // The Slurm scripts of the plan.
    let res = coachnet(&["slurm", dir, "--mem", "3G"]);
    assert!(res.status.success());
    let layer = std::fs::read_to_string(out.join("slurm/layer-0.sbatch")).unwrap();
    assert!(layer.contains("#SBATCH --mem=3G") && layer.contains("#SBATCH --cpus-per-task=2"));
}

#[test]
fn ctrl_c_stops_every_job_process_of_a_run_by_jobs() {
    use std::os::unix::process::CommandExt;
    let out = temp_dir("jobs-interrupted-processes");
    // Its own process group, as a shell gives a foreground job: Ctrl-C reaches every process.
    let mut child = Command::new(env!("CARGO_BIN_EXE_coachnet"))
        .args(smoke_experiment_args(&out, &["--jobs", "2"]))
        .process_group(0)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_for(&out.join("jobs/stage1-seed-1.done.json"), &mut child);
    let group = format!("-{}", child.id());
    let (succeeded, stderr) = interrupt(child, &group);
    assert!(!succeeded);
    assert!(stderr.contains("interrupted while jobs ran"), "{stderr}");
    assert!(
        !stderr.contains("failed"),
        "stopped jobs are not failures: {stderr}"
    );
    assert!(!out.join("jobs/report.done.json").exists());
    // It continues to the figures of an uninterrupted run.
    succeeds(&smoke_experiment_args(&out, &["--jobs", "2"]));
    assert_eq!(report_figures(&out), report_figures(experiment()));
}

#[test]
fn more_arms_widen_a_finished_experiment_to_the_figures_of_one_run_with_them_all() {
    // The shared experiment cut down to VMC and ADV, as if it had been run with those alone.
    let out = temp_dir("jobs-widened");
    std::fs::create_dir_all(&out).unwrap();
    copy_tree(experiment(), &out);
    let narrow =
        coachnet::config::Config::resolve("smoke", &[r#"experiment.arms=["vmc", "adv"]"#.into()])
            .unwrap();
    let plan = coachnet::experiment::Plan::new(&[1, 2], &narrow.experiment.arms).unwrap();
    std::fs::write(out.join("config.toml"), narrow.to_toml()).unwrap();
    std::fs::write(out.join("plan.json"), serde_json::to_string(&plan).unwrap()).unwrap();
    std::fs::remove_dir_all(out.join("report")).unwrap();
    std::fs::remove_file(out.join("jobs/report.done.json")).unwrap();
    for seed in [1, 2] {
        for arm in ["plr", "random", "learnability"] {
            std::fs::remove_dir_all(out.join(format!("seed-{seed}/{arm}"))).unwrap();
            std::fs::remove_file(out.join(format!("jobs/{arm}-seed-{seed}.done.json"))).unwrap();
        }
    }
    let dir = out.to_str().unwrap();
    succeeds(&["report", dir]);
    assert_eq!(
        report_figures(&out)["arms"],
        serde_json::json!(["vmc", "adv"])
    );
    let modified = |run: &str| {
        std::fs::metadata(out.join(run).join("evaluations.jsonl"))
            .unwrap()
            .modified()
            .unwrap()
    };
    let finished = modified("seed-1/adv");
    // The preset's five arms over the same seeds: only the three new arms and the report run.
    let stderr = succeeds(&smoke_experiment_args(&out, &[]));
    assert!(stderr.contains("6 new jobs"), "{stderr}");
    assert_eq!(
        modified("seed-1/adv"),
        finished,
        "a finished arm is not run again"
    );
    assert_eq!(report_figures(&out), report_figures(experiment()));
}
