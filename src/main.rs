//! The `coachnet` binary: the command line on the built-in environments.

/// The learner's tensors and rapier's per-step buffers are many small, short-lived allocations,
/// which mimalloc serves faster than the system allocator; results are the same bit for bit.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> anyhow::Result<()> {
    coachnet::cli::main(coachnet::registry::EnvRegistry::builtin())
}
