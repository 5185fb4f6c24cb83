//! Ctrl-C: a request to stop that long-running drivers check at every control step, so a run
//! stops between steps, with every file it wrote whole, and says how to go on.

use std::sync::Once;
use std::sync::atomic::{AtomicBool, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);
static EVALUATIONS_STOP: AtomicBool = AtomicBool::new(false);
static INSTALL: Once = Once::new();

/// Installs the Ctrl-C handler (once per process). A second Ctrl-C while the first is being
/// handled ends the process at once.
pub fn install_handler() {
    INSTALL.call_once(|| {
        let installed = ctrlc::set_handler(|| {
            if REQUESTED.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
            eprintln!("\ninterrupt: stopping at the next control step (Ctrl-C again to quit now)");
        });
        if let Err(e) = installed {
            eprintln!("warning: no Ctrl-C handler ({e}); Ctrl-C ends the process at once");
        }
    });
}

/// Whether a stop was requested.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst)
}

/// Requests a stop, as Ctrl-C does.
pub fn request() {
    REQUESTED.store(true, Ordering::SeqCst);
}

/// Makes a stop end an evaluation at its next control step too: for the commands that only
/// evaluate. In a training run an evaluation (a checkpoint's, Table 1's) runs to its end and the
/// run stops at its next step, where it can write a resume point.
pub fn stop_evaluations_too() {
    EVALUATIONS_STOP.store(true, Ordering::SeqCst);
}

/// Whether an evaluation should stop now: a stop was requested and this process only evaluates.
pub fn evaluation_should_stop() -> bool {
    requested() && EVALUATIONS_STOP.load(Ordering::SeqCst)
}
