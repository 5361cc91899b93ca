//! Append-only CSV files whose rows reach the disk as they are produced (one `write` per
//! row, no user-space buffer), and whose length is remembered in checkpoints: on resume a
//! file is cut back to the length it had at the checkpoint, so rows written after it (and
//! then lost with the process) are neither kept twice nor missing.

use anyhow::{bail, Context, Result};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

pub const CURVE_COLUMNS: [&str; 7] = [
    "env_step",
    "wall_time_s",
    "episode",
    "return",
    "length",
    "mean_abs_lateral_error_m",
    "terminated",
];
/// `completed`: evaluation episodes that reached the time limit without leaving the road or
/// hitting anything (the "drives whole episodes" count); `speed_mean_mps`: the mean
/// over episodes of each one's mean forward speed (a car parked in its lane completes too);
/// `stalled`: the unfinished episodes that the stall rule ended (the rest left the road or
/// hit something), so a slow policy's failures read apart from a careless one's.
pub const EVAL_COLUMNS: [&str; 9] = [
    "env_step",
    "episodes",
    "return_mean",
    "return_std",
    "lateral_error_mean_m",
    "lateral_error_std_m",
    "completed",
    "speed_mean_mps",
    "stalled",
];
/// `update,env_step` then `agents::Metrics::COLUMNS`.
pub fn train_columns() -> Vec<&'static str> {
    let mut c = vec!["update", "env_step"];
    c.extend(agents::Metrics::COLUMNS);
    c
}

pub struct CsvLog {
    path: PathBuf,
    file: File,
    /// Bytes written so far (header included).
    len: u64,
    columns: usize,
}

impl CsvLog {
    /// Opens `path` for appending, cut back to `keep_bytes` (0: start afresh with the header).
    pub fn open(path: &Path, columns: &[&str], keep_bytes: u64) -> Result<CsvLog> {
        let mut file = OpenOptions::new()
            .create(true)
            .read(true)
            .write(true)
            .truncate(false)
            .open(path)
            .with_context(|| format!("opening {}", path.display()))?;
        let on_disk = file.metadata()?.len();
        if on_disk < keep_bytes {
            bail!(
                "{} has {on_disk} bytes but the checkpoint recorded {keep_bytes}: the file was \
                 cut or replaced after the checkpoint",
                path.display()
            );
        }
        file.set_len(keep_bytes)
            .with_context(|| format!("truncating {}", path.display()))?;
        use std::io::Seek;
        file.seek(std::io::SeekFrom::End(0))?;
        let mut log = CsvLog {
            path: path.to_path_buf(),
            file,
            len: keep_bytes,
            columns: columns.len(),
        };
        if keep_bytes == 0 {
            log.write_line(&columns.join(","))?;
        }
        Ok(log)
    }

    pub fn len_bytes(&self) -> u64 {
        self.len
    }

    /// Appends one row of already formatted fields.
    pub fn row(&mut self, fields: &[String]) -> Result<()> {
        assert_eq!(
            fields.len(),
            self.columns,
            "{}: wrong field count",
            self.path.display()
        );
        self.write_line(&fields.join(","))
    }

    fn write_line(&mut self, line: &str) -> Result<()> {
        let bytes = format!("{line}\n");
        if super::fault::due("csv-row") {
            let _ = self.file.write_all(&bytes.as_bytes()[..bytes.len() / 2]);
            super::fault::die("csv-row");
        }
        self.file
            .write_all(bytes.as_bytes())
            .with_context(|| format!("appending to {}", self.path.display()))?;
        self.len += bytes.len() as u64;
        Ok(())
    }

    /// Forces the rows to stable storage (before a checkpoint records their length).
    pub fn sync(&self) -> Result<()> {
        self.file
            .sync_data()
            .with_context(|| format!("syncing {}", self.path.display()))
    }
}

/// A float as the CSVs write it: Rust's shortest round-trip form, so equal values give equal
/// text and the files compare byte for byte.
pub fn num(x: f64) -> String {
    format!("{x}")
}

/// An optional value: empty when an algorithm lacks it, never invented.
pub fn opt(x: Option<f64>) -> String {
    x.map(num).unwrap_or_default()
}
