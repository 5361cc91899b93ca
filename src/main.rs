//! `bench`: the command-line front end. Wires the `sim` and `agents` crates together; the
//! commands live in the library (`src/lib.rs`).

use clap::Parser;

fn main() {
    bench::process::retain_freed_memory();
    // Before any thread exists, so that libtorch's threads inherit it. Results keep their
    // bits (docs/performance.md: trained agents of all three algorithms, bf16 and fp32).
    agents::subnormals::flush_to_zero();
    sim::render::prepare_headless_environment();
    let cli = bench::Cli::parse();
    if !matches!(cli.command, bench::Command::Worker(_)) {
        bench::process::default_sigpipe();
    }
    bench::logging::init(cli.log_level);
    if let Err(err) = bench::execute(cli) {
        eprintln!("error: {err:#}");
        std::process::exit(1);
    }
}
