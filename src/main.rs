//! The `coachnet` binary: the command line on the built-in environments.

fn main() -> anyhow::Result<()> {
    coachnet::cli::main(coachnet::registry::EnvRegistry::builtin())
}
