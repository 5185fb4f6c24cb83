//! The `[slurm]` requests in Slurm's own formats, checked before any of them is written into a
//! batch script: a value outside the format is refused with the format expected, so nothing
//! (a newline and a `#SBATCH` line, say) reaches a script unvalidated.

use crate::config::ranges::out_of_range;
use crate::config::schema::SlurmConfig;
use crate::error::Result;

impl SlurmConfig {
    /// Checks `cpus_per_task`, `mem`, `time` and `partition`, each against Slurm's format.
    pub fn validate(&self) -> Result<()> {
        crate::config::ranges::int_range(
            "slurm.cpus_per_task",
            self.cpus_per_task as u64,
            1,
            1024,
        )?;
        if !is_memory(&self.mem) {
            return Err(out_of_range(
                "slurm.mem",
                &format!("{:?}", self.mem),
                "Slurm's --mem: a whole number with an optional unit K, M, G or T (e.g. 8G)",
            ));
        }
        if !is_time(&self.time) {
            return Err(out_of_range(
                "slurm.time",
                &format!("{:?}", self.time),
                "Slurm's --time: minutes, minutes:seconds, hours:minutes:seconds, days-hours, \
                 days-hours:minutes, days-hours:minutes:seconds (e.g. 12:00:00 or 2-00:00:00), \
                 or UNLIMITED",
            ));
        }
        if !is_partition(&self.partition) {
            return Err(out_of_range(
                "slurm.partition",
                &format!("{:?}", self.partition),
                "empty (the cluster's default), or partition names of letters, digits, `_`, `-` \
                 and `.`, separated by commas",
            ));
        }
        Ok(())
    }
}

fn digits(text: &str) -> bool {
    !text.is_empty() && text.bytes().all(|b| b.is_ascii_digit())
}

/// `--mem`: `<size>[K|M|G|T]`.
pub(crate) fn is_memory(text: &str) -> bool {
    let size = text
        .strip_suffix(['K', 'M', 'G', 'T', 'k', 'm', 'g', 't'])
        .unwrap_or(text);
    digits(size)
}

/// `--time`: the six forms of sbatch(1), or `UNLIMITED` / `INFINITE`.
pub(crate) fn is_time(text: &str) -> bool {
    if matches!(text, "UNLIMITED" | "INFINITE" | "unlimited" | "infinite") {
        return true;
    }
    let (days, clock) = match text.split_once('-') {
        Some((days, rest)) => (Some(days), rest),
        None => (None, text),
    };
    if days.is_some_and(|d| !digits(d)) {
        return false;
    }
    let parts: Vec<&str> = clock.split(':').collect();
    let counts = match days {
        // days-hours, days-hours:minutes, days-hours:minutes:seconds
        Some(_) => (1..=3).contains(&parts.len()),
        // minutes, minutes:seconds, hours:minutes:seconds
        None => (1..=3).contains(&parts.len()),
    };
    counts && parts.iter().all(|p| digits(p))
}

/// `--partition`: empty, or one token of names separated by commas.
pub(crate) fn is_partition(text: &str) -> bool {
    text.is_empty()
        || text.split(',').all(|name| {
            !name.is_empty()
                && name
                    .bytes()
                    .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.'))
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slurm_memory_by_hand() {
        for ok in ["4G", "8000", "512M", "1t", "0"] {
            assert!(is_memory(ok), "{ok}");
        }
        for bad in ["lots", "", "G", "4GB", "4 G", "-1G", "4G\n#SBATCH --x"] {
            assert!(!is_memory(bad), "{bad:?}");
        }
    }

    #[test]
    fn slurm_time_by_hand() {
        for ok in [
            "30",
            "30:00",
            "12:00:00",
            "2-00",
            "2-12:30",
            "2-12:30:00",
            "UNLIMITED",
        ] {
            assert!(is_time(ok), "{ok}");
        }
        for bad in [
            "forever",
            "",
            "1:2:3:4",
            "2-",
            "-12",
            "12:00:00\n#SBATCH --x",
            "1.5",
            "2-1:2:3:4",
        ] {
            assert!(!is_time(bad), "{bad:?}");
        }
    }

    #[test]
    fn a_partition_is_one_token() {
        for ok in ["", "cpu", "gpu-a100", "short,long", "p_1.x"] {
            assert!(is_partition(ok), "{ok}");
        }
        for bad in ["cpu\n#SBATCH --x", "a b", "cpu,", ",cpu", "cpu;rm"] {
            assert!(!is_partition(bad), "{bad:?}");
        }
    }

    #[test]
    fn a_bad_request_names_its_key_and_the_format() {
        let mut slurm = SlurmConfig {
            cpus_per_task: 4,
            mem: "4G".into(),
            time: "12:00:00".into(),
            partition: String::new(),
        };
        assert!(slurm.validate().is_ok());
        slurm.mem = "lots".into();
        let message = slurm.validate().unwrap_err().to_string();
        assert!(
            message.contains("slurm.mem") && message.contains("8G"),
            "{message}"
        );
        slurm.mem = "4G".into();
        slurm.time = "forever".into();
        let message = slurm.validate().unwrap_err().to_string();
        assert!(
            message.contains("slurm.time") && message.contains("12:00:00"),
            "{message}"
        );
    }
}
