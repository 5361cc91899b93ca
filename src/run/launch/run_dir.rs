//! A run's directory: made with its `run.toml` (`bench run`, `--emit slurm`), and read back
//! by the commands that take one (`bench run-job`, `bench status`).

use crate::machine::Machine;
use crate::run::plan::{Plan, Provenance, RunFile, RUN_FILE};
use anyhow::{bail, Context, Result};
use std::path::Path;

/// Makes the new run directory `out` with its `run.toml` (`bench run` and `--emit slurm`).
pub fn create(out: &Path, plan: &Plan, machine: Option<Machine>) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let written = RunFile {
        provenance: provenance(),
        machine,
        plan_sha256: None,
        plan: plan.clone(),
    }
    .write(out);
    if let Err(e) = written {
        // The folder is ours and holds nothing yet: leave no half-made run behind (a
        // full or read-only disk fails here, before any job starts).
        let _ = std::fs::remove_dir_all(out);
        return Err(e.context(format!("starting the run in {}", out.display())));
    }
    Ok(())
}

/// The software and command behind the run, for `run.toml` (never compared on resume).
fn provenance() -> Provenance {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let mut rev = git(&["rev-parse", "HEAD"]).unwrap_or_else(|| "unknown".into());
    if git(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty()) {
        rev.push_str("-dirty");
    }
    let libtorch = option_env!("LIBTORCH")
        .and_then(|dir| std::fs::read_to_string(Path::new(dir).join("version.py")).ok())
        .and_then(|text| {
            text.lines()
                .find_map(|l| l.strip_prefix("__version__ = "))
                .map(|v| v.trim_matches(|c| c == '\'' || c == '"').to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    Provenance {
        command: std::env::args().collect(),
        git_revision: rev,
        bench_version: env!("CARGO_PKG_VERSION").into(),
        tch_version: "0.26.0".into(),
        libtorch_version: libtorch,
        cores: crate::machine::cores(),
    }
}

/// The run file of `dir` for a command that runs its jobs (`bench run-job`): read as
/// [`read`] reads it, and its plan checked as `--resume` checks it
/// ([`crate::run::plan::recorded::check`]).
pub fn read_checked(dir: &Path) -> Result<RunFile> {
    read(dir)?;
    crate::run::plan::recorded::read_checked(dir)
}

/// The run file of `dir`, with errors that say what `dir` is instead.
pub fn read(dir: &Path) -> Result<RunFile> {
    if !dir.is_dir() {
        bail!("{}: no such run directory", dir.display());
    }
    if !dir.join(RUN_FILE).is_file() {
        bail!(
            "{} is not a bench run: it has no {RUN_FILE} (`bench run ... --emit slurm` or \
             `bench run` makes one)",
            dir.display()
        );
    }
    RunFile::read(dir)
}
