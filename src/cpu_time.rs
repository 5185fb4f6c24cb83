//! The CPU time of this process: user plus system time over every thread, as `getrusage`
//! reports it. Beside a wall time, it is the steadier measure of what a run cost on a shared
//! machine: a job that waits for a core spends wall time but no CPU time.

use std::time::Duration;

/// User plus system CPU time of this process so far, over all its threads; `None` where the
/// platform does not report it.
pub fn process_cpu_time() -> Option<Duration> {
    #[cfg(unix)]
    {
        use nix::sys::resource::{UsageWho, getrusage};
        let usage = getrusage(UsageWho::RUSAGE_SELF).ok()?;
        let of = |t: nix::sys::time::TimeVal| {
            Duration::from_secs(t.tv_sec().max(0) as u64)
                + Duration::from_micros(t.tv_usec().max(0) as u64)
        };
        Some(of(usage.user_time()) + of(usage.system_time()))
    }
    #[cfg(not(unix))]
    {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Instant;

    #[test]
    fn busy_work_adds_cpu_time_and_it_never_runs_backwards() {
        let before = process_cpu_time().expect("getrusage works on this platform");
        let deadline = Instant::now() + Duration::from_secs(20);
        let (mut last, mut x) = (before, 1.0f64);
        // Busy work until 20 ms of CPU time have been counted: however loaded the machine, a
        // running thread is charged for it, while a clock that stood still never gets there.
        while last - before < Duration::from_millis(20) {
            for _ in 0..100_000 {
                x = std::hint::black_box(x * 1.000_000_1 + 1e-9);
            }
            let now = process_cpu_time().unwrap();
            assert!(
                now >= last,
                "CPU time ran backwards: {now:?} after {last:?}"
            );
            last = now;
            assert!(
                Instant::now() < deadline,
                "20 s of busy work counted {:?} of CPU time",
                last - before
            );
        }
        std::hint::black_box(x);
    }
}
