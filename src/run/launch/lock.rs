//! One process per job at a time: a job directory's `job.lock` is held (an OS file lock,
//! `flock`, which Linux maps onto NFS locks on a shared filesystem) for as long as a process
//! runs the job. Every path that runs a job (`bench run`'s workers, `bench run-job`, a Slurm
//! array task) goes through [`super::run_job`], which takes it first; a second process on
//! the same job refuses instead of deleting the first one's temporary checkpoint or appending
//! to its CSVs. The lock goes with the process, however it ends, so a killed job never
//! leaves a stale lock behind. The file stays (removing it would race with a new holder) and
//! says who holds it, for the error message and `bench status`.
//!
//! `bench run` also holds its run directory's `run.lock` from the moment it makes (or
//! resumes) the directory until its last worker ends: between the two, no job lock may be
//! held, and the directory is still this process's. [`owner`] reads both, so no other command
//! replaces, deletes or resumes a directory a live process is writing (`acquire_run`, then
//! [`job_owner`]).

use anyhow::{bail, Context, Result};
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::Path;
use std::time::Duration;

pub const LOCK_FILE: &str = "job.lock";
/// The run directory's own lock, held by `bench run` (not by a Slurm array's tasks: each
/// holds its job's lock).
pub const RUN_LOCK_FILE: &str = "run.lock";

/// Held while a job runs; released when dropped (or when the process ends).
#[derive(Debug)]
pub struct JobLock {
    _file: File,
}

/// Who holds a job's lock, as its holder wrote it: `pid P on HOST since ISO-8601 UTC`.
fn describe_self() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .unwrap_or_else(|_| "an unknown host".into());
    let since = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() as i64);
    let slurm = match (
        std::env::var("SLURM_ARRAY_JOB_ID"),
        std::env::var("SLURM_ARRAY_TASK_ID"),
    ) {
        (Ok(a), Ok(t)) => format!(", Slurm task {a}_{t}"),
        _ => String::new(),
    };
    format!(
        "pid {} on {host}{slurm}, since {} (UTC)",
        std::process::id(),
        crate::logging::utc(since)
    )
}

fn open(path: &Path) -> Result<File> {
    OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)
        .with_context(|| format!("opening {}", path.display()))
}

fn holder_text(file: &mut File) -> String {
    let mut text = String::new();
    let _ = file.rewind().and_then(|_| file.read_to_string(&mut text));
    match text.trim() {
        "" => "another process".to_string(),
        t => t.to_string(),
    }
}

/// Takes the lock of `job_dir` (created if missing) or says who holds it. A few short retries
/// cover `bench status`, which probes the lock for an instant.
pub fn acquire(job_dir: &Path, job_name: &str) -> Result<JobLock> {
    std::fs::create_dir_all(job_dir).with_context(|| format!("creating {}", job_dir.display()))?;
    take(&job_dir.join(LOCK_FILE), |who| {
        format!(
            "{job_name} is already running ({who}): one process per job at a time; wait for \
             it to end, or stop it, then run this again (it continues from its checkpoint)"
        )
    })
}

/// Takes the run directory's lock (`run_dir` exists) or says who holds it.
pub fn acquire_run(run_dir: &Path) -> Result<JobLock> {
    take(&run_dir.join(RUN_LOCK_FILE), |who| {
        format!(
            "{} is being written by another bench run ({who}): one process per run \
             directory; wait for it to end, or stop it, then run this again",
            run_dir.display()
        )
    })
}

fn take(path: &Path, refusal: impl Fn(&str) -> String) -> Result<JobLock> {
    let mut file = open(path)?;
    for attempt in 0..5 {
        match file.try_lock() {
            Ok(()) => {
                file.set_len(0)
                    .and_then(|_| file.rewind())
                    .and_then(|_| writeln!(file, "{}", describe_self()))
                    .and_then(|_| file.flush())
                    .with_context(|| format!("writing {}", path.display()))?;
                return Ok(JobLock { _file: file });
            }
            Err(TryLockError::WouldBlock) if attempt < 4 => {
                std::thread::sleep(Duration::from_millis(200))
            }
            Err(TryLockError::WouldBlock) => bail!("{}", refusal(&holder_text(&mut file))),
            Err(TryLockError::Error(e)) => {
                return Err(e).with_context(|| format!("locking {}", path.display()))
            }
        }
    }
    unreachable!("the last attempt returns")
}

/// `Some(holder)` while a process runs the job in `job_dir`; `None` when none does (or the
/// job never started). Probes with a shared lock, released at once.
pub fn holder(job_dir: &Path) -> Result<Option<String>> {
    holder_of(&job_dir.join(LOCK_FILE))
}

/// `Some(holder)` while a `bench run` holds the run directory's own lock.
pub fn run_holder(run_dir: &Path) -> Result<Option<String>> {
    holder_of(&run_dir.join(RUN_LOCK_FILE))
}

/// Who holds one of the job locks of `plan` in `run_dir`, named with the job, if anyone.
pub fn job_owner(run_dir: &Path, plan: &crate::run::plan::Plan) -> Result<Option<String>> {
    for job in &plan.jobs {
        if let Some(who) = holder(&run_dir.join(&job.dir))? {
            return Ok(Some(format!("job {}, {who}", job.dir)));
        }
    }
    Ok(None)
}

fn holder_of(path: &Path) -> Result<Option<String>> {
    if !path.is_file() {
        return Ok(None);
    }
    let mut file = File::open(path).with_context(|| format!("opening {}", path.display()))?;
    match file.try_lock_shared() {
        Ok(()) => Ok(None),
        Err(TryLockError::WouldBlock) => Ok(Some(holder_text(&mut file))),
        Err(TryLockError::Error(e)) => {
            Err(e).with_context(|| format!("probing {}", path.display()))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_holder_is_refused_until_the_first_lets_go() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("lvm/seed-0");
        assert_eq!(holder(&dir).unwrap(), None);
        let first = acquire(&dir, "lvm/seed-0").unwrap();
        let who = holder(&dir).unwrap().expect("held");
        assert!(
            who.contains(&format!("pid {}", std::process::id())),
            "{who}"
        );
        // When, as a date a reader can take in: `since 2026-12-19T23:14:01Z (UTC)`.
        let when = who.split(" since ").nth(1).expect("since");
        assert!(
            when.starts_with("20") && when.contains('T') && when.ends_with("Z (UTC)"),
            "{who}"
        );
        let err = acquire(&dir, "lvm/seed-0").unwrap_err().to_string();
        assert!(err.contains("lvm/seed-0 is already running"), "{err}");
        assert!(err.contains(&who), "{err}");
        drop(first);
        assert_eq!(holder(&dir).unwrap(), None);
        let _again = acquire(&dir, "lvm/seed-0").unwrap();
    }
}
