//! A small stderr logger for `--log-level`: `LEVEL message`, printed above any progress bars.

use log::{Level, LevelFilter, Metadata, Record};
use std::sync::OnceLock;

struct StderrLogger;

static BARS: OnceLock<indicatif::MultiProgress> = OnceLock::new();

impl log::Log for StderrLogger {
    fn enabled(&self, metadata: &Metadata) -> bool {
        metadata.level() <= log::max_level()
    }

    fn log(&self, record: &Record) {
        if !self.enabled(record.metadata()) {
            return;
        }
        let line = format!("{:<5} {}", record.level(), record.args());
        // Never `eprintln!`: it panics when stderr is a closed pipe, as it is for a worker
        // whose parent died; a lost log line is better than a panic.
        let write = || {
            use std::io::Write;
            let _ = writeln!(std::io::stderr(), "{line}");
        };
        match BARS.get() {
            Some(bars) => bars.suspend(write),
            None => write(),
        }
    }

    fn flush(&self) {}
}

static LOGGER: StderrLogger = StderrLogger;

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum LogLevel {
    Error,
    Warn,
    Info,
    Debug,
    Trace,
}

impl LogLevel {
    pub fn filter(self) -> LevelFilter {
        match self {
            LogLevel::Error => Level::Error.to_level_filter(),
            LogLevel::Warn => Level::Warn.to_level_filter(),
            LogLevel::Info => Level::Info.to_level_filter(),
            LogLevel::Debug => Level::Debug.to_level_filter(),
            LogLevel::Trace => Level::Trace.to_level_filter(),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            LogLevel::Error => "error",
            LogLevel::Warn => "warn",
            LogLevel::Info => "info",
            LogLevel::Debug => "debug",
            LogLevel::Trace => "trace",
        }
    }
}

pub fn init(level: LogLevel) {
    // A second call (there is none in the binary) would only keep the first logger.
    let _ = log::set_logger(&LOGGER);
    log::set_max_level(level.filter());
}

/// Routes log lines through the progress bars so they do not tear them.
pub fn attach_bars(bars: &indicatif::MultiProgress) {
    let _ = BARS.set(bars.clone());
}
