//! Append-only CSV files whose rows reach the disk as they are produced (one `write` per
//! row, no user-space buffer), and whose length is remembered in checkpoints: on resume a
//! file is cut back to the length it had at the checkpoint, so rows written after it (and
//! then lost with the process) are neither kept twice nor missing.

use crate::records::{self, Record};
use anyhow::{bail, Context, Result};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

/// An append-only file of `R` rows (see [`crate::records`] for the formats).
pub struct CsvLog<R> {
    path: PathBuf,
    file: File,
    /// Bytes written so far (header included).
    len: u64,
    row: PhantomData<R>,
}

impl<R: Record> CsvLog<R> {
    /// Opens `path` for appending, cut back to `keep_bytes` (0: start afresh with the header).
    pub fn open(path: &Path, keep_bytes: u64) -> Result<CsvLog<R>> {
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
            row: PhantomData,
        };
        if keep_bytes == 0 {
            log.write_line(&records::header::<R>())?;
        }
        Ok(log)
    }

    pub fn len_bytes(&self) -> u64 {
        self.len
    }

    /// Appends one row, in one write.
    pub fn append(&mut self, row: &R) -> Result<()> {
        let line = records::line(row)
            .with_context(|| format!("formatting a row of {}", self.path.display()))?;
        self.write_line(&line)
    }

    /// Writes `bytes` (a whole line, newline included).
    fn write_line(&mut self, bytes: &str) -> Result<()> {
        if crate::run::fault::due("csv-row") {
            let _ = self.file.write_all(&bytes.as_bytes()[..bytes.len() / 2]);
            crate::run::fault::die("csv-row");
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
