//! Reading a run's per-job CSVs back for the report.

use anyhow::{bail, Context, Result};
use std::path::Path;

/// One row of `eval.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalPoint {
    pub env_step: u64,
    pub return_mean: f64,
    pub lateral_error_mean_m: f64,
    /// Episodes evaluated, and of those the ones that reached the time limit (`None` in an
    /// `eval.csv` written before the `completed` column existed).
    pub episodes: u64,
    pub completed: Option<u64>,
    pub speed_mean_mps: Option<f64>,
    /// Of the unfinished episodes, those the stall rule ended (`None` before the column).
    pub stalled: Option<u64>,
}

/// A job's training throughput: env steps and updates over the job's wall time (evaluations
/// and checkpoints included), from the last rows of `curve.csv` and `train.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct Throughput {
    pub env_steps: u64,
    pub updates: u64,
    pub wall_s: f64,
}

/// Reads a CSV into its header and rows of fields.
fn read_csv(path: &Path) -> Result<(Vec<String>, Vec<Vec<String>>)> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    // Every row the harness writes ends with a newline: a file that does not was cut
    // mid-row (a job killed and not resumed, or a damaged copy), and half a number must not
    // be summarised as a number.
    if !text.is_empty() && !text.ends_with('\n') {
        let last = text.lines().count();
        bail!(
            "{} line {last}: torn last line (no newline at the end); resume the run with \
             `bench run ... --resume` to cut it back, or delete that line",
            path.display()
        );
    }
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .with_context(|| format!("{} is empty", path.display()))?
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .filter(|l| !l.is_empty())
        .map(|l| l.split(',').map(str::to_string).collect::<Vec<_>>())
        .collect::<Vec<_>>();
    for (i, r) in rows.iter().enumerate() {
        if r.len() != header.len() {
            bail!(
                "{} line {}: {} fields, header has {}",
                path.display(),
                i + 2,
                r.len(),
                header.len()
            );
        }
    }
    Ok((header, rows))
}

fn column(header: &[String], name: &str, path: &Path) -> Result<usize> {
    header
        .iter()
        .position(|h| h == name)
        .with_context(|| format!("{} has no column `{name}`", path.display()))
}

pub fn eval_points(path: &Path) -> Result<Vec<EvalPoint>> {
    let (header, rows) = read_csv(path)?;
    let (s, r, l, n) = (
        column(&header, "env_step", path)?,
        column(&header, "return_mean", path)?,
        column(&header, "lateral_error_mean_m", path)?,
        column(&header, "episodes", path)?,
    );
    let done = column(&header, "completed", path).ok();
    let speed = column(&header, "speed_mean_mps", path).ok();
    let stalled = column(&header, "stalled", path).ok();
    rows.iter()
        .enumerate()
        .map(|(i, row)| {
            let field = |k: usize| -> Result<f64> {
                row[k].parse::<f64>().with_context(|| {
                    format!(
                        "{} line {}: `{}` is not a number",
                        path.display(),
                        i + 2,
                        row[k]
                    )
                })
            };
            Ok(EvalPoint {
                env_step: field(s)? as u64,
                return_mean: field(r)?,
                lateral_error_mean_m: field(l)?,
                episodes: field(n)? as u64,
                completed: done.map(field).transpose()?.map(|c| c as u64),
                speed_mean_mps: speed.map(field).transpose()?,
                stalled: stalled.map(field).transpose()?.map(|c| c as u64),
            })
        })
        .collect()
}

/// The last value of `name` in a CSV, parsed as a number (`None` if it has no rows).
fn last_number(path: &Path, name: &str) -> Result<Option<f64>> {
    let (header, rows) = read_csv(path)?;
    let k = column(&header, name, path)?;
    rows.last()
        .map(|row| {
            row[k].parse::<f64>().with_context(|| {
                format!(
                    "{} line {}: `{}` is not a number",
                    path.display(),
                    rows.len() + 1,
                    row[k]
                )
            })
        })
        .transpose()
}

/// `None` until the job has finished a training episode.
pub fn throughput(job_dir: &Path) -> Result<Option<Throughput>> {
    let curve = job_dir.join("curve.csv");
    let train = job_dir.join("train.csv");
    if !curve.is_file() {
        return Ok(None);
    }
    let (Some(steps), Some(wall)) = (
        last_number(&curve, "env_step")?,
        last_number(&curve, "wall_time_s")?,
    ) else {
        return Ok(None);
    };
    let updates = if train.is_file() {
        last_number(&train, "update")?.unwrap_or(0.0)
    } else {
        0.0
    };
    Ok(Some(Throughput {
        env_steps: steps as u64,
        updates: updates as u64,
        wall_s: wall,
    }))
}
