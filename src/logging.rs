//! A small stderr logger for `--log-level`: `LEVEL message`, printed above any progress bars;
//! a process that runs a job also appends its lines, time-stamped, to the job's `job.log`.

use log::{Level, LevelFilter, Metadata, Record};
use std::io::Write;
use std::sync::{Mutex, OnceLock};

struct StderrLogger;

static BARS: OnceLock<indicatif::MultiProgress> = OnceLock::new();
static FILE: OnceLock<Mutex<std::fs::File>> = OnceLock::new();

impl log::Log for StderrLogger {
    fn enabled(&self, metadata: &Metadata) -> bool {
        metadata.level() <= log::max_level()
    }

    fn log(&self, record: &Record) {
        if !self.enabled(record.metadata()) {
            return;
        }
        let line = format!("{:<5} {}", record.level(), record.args());
        to_file_only(&line);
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

/// From now on, this process's log lines are also appended to `path` (one file per process;
/// a later call is ignored).
pub fn also_to_file(path: &std::path::Path) -> anyhow::Result<()> {
    use anyhow::Context;
    let file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .with_context(|| format!("opening {}", path.display()))?;
    let _ = FILE.set(Mutex::new(file));
    Ok(())
}

/// One line into the file of [`also_to_file`] (if any), not on stderr: the error that ends a
/// job, which `main` prints on stderr itself.
pub fn to_file_only(line: &str) {
    if let Some(file) = FILE.get() {
        if let Ok(mut f) = file.lock() {
            // A full disk must not stop the training over a log line.
            let _ = writeln!(f, "{} {line}", utc_now());
        }
    }
}

fn utc_now() -> String {
    utc(std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs()) as i64)
}

/// `YYYY-MM-DDTHH:MM:SSZ` of unix time `secs` (civil-from-days, H. Hinnant's algorithm).
pub(crate) fn utc(secs: i64) -> String {
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    #[test]
    fn utc_times_match_the_calendar() {
        assert_eq!(super::utc(0), "1970-01-01T00:00:00Z");
        assert_eq!(super::utc(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(super::utc(1_797_425_999), "2026-12-16T12:59:59Z");
    }
}
