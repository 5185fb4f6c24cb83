//! A plan as Slurm job arrays: one array per dependency layer (stage 1; the arms that need only
//! stage 1; the arms that follow ADV; the report), each after the one before (`afterok`). Every
//! array task runs `coachnet job <dir> <id>`, so a resubmission skips what has finished.

use std::path::{Path, PathBuf};

use crate::config::SlurmConfig;
use crate::error::{Error, Result};
use crate::experiment::plan::Plan;
use crate::run_dir::write_atomic;

/// Writes `<dir>/slurm/`: a batch script and a job list per layer, and `submit.sh`, which
/// submits them with their dependencies and prints the last array's job id. `program` is the
/// binary the tasks run (on a shared file system; the path is written as given).
pub fn write_slurm_scripts(
    dir: &Path,
    plan: &Plan,
    resources: &SlurmConfig,
    program: &Path,
) -> Result<PathBuf> {
    resources.validate()?;
    let dir = std::path::absolute(dir).map_err(|e| Error::io(dir, e))?;
    let program = std::path::absolute(program).map_err(|e| Error::io(program, e))?;
    let slurm = dir.join("slurm");
    std::fs::create_dir_all(&slurm).map_err(|e| Error::io(&slurm, e))?;
    let jobs_dir = dir.join("jobs");
    std::fs::create_dir_all(&jobs_dir).map_err(|e| Error::io(&jobs_dir, e))?;
    let mut submit = String::from(
        "#!/usr/bin/env bash\n\
         # Submits this experiment to Slurm, one job array per layer of its plan, each after the\n\
         # one before. Finished jobs are skipped, so running it again continues the experiment.\n\
         set -euo pipefail\n\
         cd \"$(dirname \"$0\")\"\n\
         after=()\n",
    );
    for (k, layer) in plan.layers().iter().enumerate() {
        let list = slurm.join(format!("layer-{k}.txt"));
        let ids: String = layer.iter().map(|j| format!("{}\n", j.id)).collect();
        write_atomic(&list, ids.as_bytes())?;
        let mut script = format!(
            "#!/usr/bin/env bash\n\
             #SBATCH --job-name=coachnet-layer-{k}\n\
             #SBATCH --array=0-{}\n\
             #SBATCH --cpus-per-task={}\n\
             #SBATCH --mem={}\n\
             #SBATCH --time={}\n\
             #SBATCH --output={}/slurm-layer-{k}-%A_%a.log\n",
            layer.len() - 1,
            resources.cpus_per_task,
            resources.mem,
            resources.time,
            jobs_dir.display(),
        );
        if !resources.partition.is_empty() {
            script.push_str(&format!("#SBATCH --partition={}\n", resources.partition));
        }
        script.push_str(&format!(
            "set -euo pipefail\n\
             id=$(sed -n \"$((SLURM_ARRAY_TASK_ID + 1))p\" '{}')\n\
             exec '{}' job '{}' \"$id\" --physics-threads \"${{SLURM_CPUS_PER_TASK:-1}}\" --quiet\n",
            list.display(),
            program.display(),
            dir.display(),
        ));
        let batch = slurm.join(format!("layer-{k}.sbatch"));
        write_atomic(&batch, script.as_bytes())?;
        submit.push_str(&format!(
            "id=$(sbatch --parsable \"${{after[@]}}\" layer-{k}.sbatch)\n\
             echo \"layer {k} ({} jobs): $id\" >&2\n\
             after=(--dependency=afterok:\"${{id%%;*}}\")\n",
            layer.len()
        ));
    }
    submit.push_str("echo \"${id%%;*}\"\n");
    let path = slurm.join("submit.sh");
    write_atomic(&path, submit.as_bytes())?;
    make_executable(&path)?;
    Ok(path)
}

fn make_executable(path: &Path) -> Result<()> {
    use std::os::unix::fs::PermissionsExt;
    let mut permissions = std::fs::metadata(path)
        .map_err(|e| Error::io(path, e))?
        .permissions();
    permissions.set_mode(0o755);
    std::fs::set_permissions(path, permissions).map_err(|e| Error::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Arm;

    #[test]
    fn one_array_per_layer_each_after_the_one_before() {
        let dir = tempfile::tempdir().unwrap();
        let plan = Plan::new(&[1, 2], &Arm::DEFAULT).unwrap();
        let resources = SlurmConfig {
            cpus_per_task: 3,
            mem: "6G".into(),
            time: "2:00:00".into(),
            partition: "cpu".into(),
        };
        let submit =
            write_slurm_scripts(dir.path(), &plan, &resources, Path::new("/opt/coachnet")).unwrap();
        let text = std::fs::read_to_string(&submit).unwrap();
        assert_eq!(text.matches("sbatch --parsable").count(), 4);
        assert_eq!(text.matches("--dependency=afterok").count(), 4);
        let layer1 = std::fs::read_to_string(dir.path().join("slurm/layer-1.sbatch")).unwrap();
        for line in [
            "#SBATCH --array=0-5",
            "#SBATCH --cpus-per-task=3",
            "#SBATCH --mem=6G",
            "#SBATCH --time=2:00:00",
            "#SBATCH --partition=cpu",
            "exec '/opt/coachnet' job",
        ] {
            assert!(layer1.contains(line), "{line} in {layer1}");
        }
        let ids = std::fs::read_to_string(dir.path().join("slurm/layer-2.txt")).unwrap();
        assert_eq!(
            ids,
            "random-seed-1\nlearnability-seed-1\nrandom-seed-2\nlearnability-seed-2\n"
        );
    }
}
