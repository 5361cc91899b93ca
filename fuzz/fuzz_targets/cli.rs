//! The CLI: arbitrary argument lists (NUL-separated) through the real clap definition and,
//! for `bench run`, through plan resolution (algorithms, presets, scenarios, `--set`), which is
//! everything `bench run --dry-run` does. Errors are fine; panics are not.
#![no_main]

use clap::Parser;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let args = std::iter::once("bench").chain(text.split('\0'));
    if let Ok(cli) = bench::Cli::try_parse_from(args) {
        if let bench::Command::Run(run) = cli.command {
            let _ = bench::run::resolve_plan(&run);
        }
    }
});
