//! Reading a run's per-job CSVs back for the report.

use anyhow::{bail, Context, Result};
use std::path::Path;

/// One row of `eval.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct EvalPoint {
    pub env_step: u64,
    pub return_mean: f64,
    pub lateral_error_mean_m: f64,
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
    let (s, r, l) = (
        column(&header, "env_step", path)?,
        column(&header, "return_mean", path)?,
        column(&header, "lateral_error_mean_m", path)?,
    );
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
            })
        })
        .collect()
}
