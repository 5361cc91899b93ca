//! Stage 1, load: each job's CSVs read back ([`crate::records`]), the jobs that have no
//! evaluation yet, and every non-finite number met on the way (the report shows them as
//! "–", so it says where they came from).

use crate::records::{self, CurveRow, EvalRow, NonFinite, TrainRow};
use crate::run::plan::Job;
use anyhow::Result;
use std::path::Path;

/// A job's training throughput: env steps and updates over the job's wall time (evaluations
/// and checkpoints included), from the last rows of `curve.csv` and `train.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct Throughput {
    pub env_steps: u64,
    pub updates: u64,
    pub wall_s: f64,
}

/// A job with at least one evaluation.
#[derive(Clone, Debug, PartialEq)]
pub struct JobData {
    pub job: Job,
    /// `eval.csv`, in order.
    pub evals: Vec<EvalRow>,
    /// `None` until the job has finished a training episode.
    pub throughput: Option<Throughput>,
}

/// Why a job of the plan is left out of the report.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Missing {
    NoEvalCsv,
    NoEvalRows,
}

impl std::fmt::Display for Missing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Missing::NoEvalCsv => "no eval.csv",
            Missing::NoEvalRows => "eval.csv has no rows yet",
        })
    }
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Loaded {
    pub jobs: Vec<JobData>,
    /// Jobs of the plan without evaluations, by job folder.
    pub missing: Vec<(String, Missing)>,
    pub non_finite: Vec<NonFinite>,
}

/// Reads every job of `jobs` under the run directory `dir`. A file that cannot be read
/// (torn, malformed) is an error naming it; a job without evaluations is listed, not fatal.
pub fn load(dir: &Path, jobs: &[Job]) -> Result<Loaded> {
    let mut out = Loaded::default();
    for job in jobs {
        let job_dir = dir.join(&job.dir);
        let path = job_dir.join("eval.csv");
        if !path.is_file() {
            out.missing.push((job.dir.clone(), Missing::NoEvalCsv));
            continue;
        }
        let evals = records::read::<EvalRow>(&path)?;
        out.non_finite.extend(evals.non_finite);
        if evals.rows.is_empty() {
            out.missing.push((job.dir.clone(), Missing::NoEvalRows));
            continue;
        }
        let throughput = throughput(&job_dir, &mut out.non_finite)?;
        out.jobs.push(JobData {
            job: job.clone(),
            evals: evals.rows,
            throughput,
        });
    }
    Ok(out)
}

/// [`load`] of each source's jobs, one [`Loaded`]; a borrowed run's jobs left out are named
/// under its directory.
pub fn load_sources(sources: &[super::sources::Source]) -> Result<Loaded> {
    let mut out = Loaded::default();
    for source in sources {
        let part = load(&source.dir, &source.jobs)?;
        out.jobs.extend(part.jobs);
        out.missing.extend(
            part.missing
                .into_iter()
                .map(|(dir, why)| (source.shown(&dir), why)),
        );
        out.non_finite.extend(part.non_finite);
    }
    Ok(out)
}

/// `None` until the job has finished a training episode.
fn throughput(job_dir: &Path, non_finite: &mut Vec<NonFinite>) -> Result<Option<Throughput>> {
    let curve = job_dir.join("curve.csv");
    let train = job_dir.join("train.csv");
    if !curve.is_file() {
        return Ok(None);
    }
    let curve = records::read::<CurveRow>(&curve)?;
    non_finite.extend(curve.non_finite);
    let Some(last) = curve.rows.last() else {
        return Ok(None);
    };
    let updates = if train.is_file() {
        let train = records::read::<TrainRow>(&train)?;
        non_finite.extend(train.non_finite);
        train.rows.last().map_or(0, |r| r.update)
    } else {
        0
    };
    Ok(Some(Throughput {
        env_steps: last.env_step,
        updates,
        wall_s: last.wall_time_s,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use agents::Algo;

    fn job(dir: &str, seed: u64) -> Job {
        Job {
            dir: dir.into(),
            algo: Algo::Lvm,
            variant: None,
            seed,
            scenario: "ring".into(),
        }
    }

    const EVAL_HEADER: &str = "env_step,episodes,return_mean,return_std,lateral_error_mean_m,\
                               lateral_error_std_m,completed,speed_mean_mps,stalled\n";

    #[test]
    fn jobs_without_evaluations_are_listed_and_non_finite_values_named() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path();
        for (dir, eval) in [
            (
                "lvm/seed-0",
                Some(format!("{EVAL_HEADER}100,2,5,0,NaN,0,2,3,0\n")),
            ),
            ("lvm/seed-1", Some(EVAL_HEADER.to_string())),
            ("lvm/seed-2", None),
        ] {
            std::fs::create_dir_all(d.join(dir)).unwrap();
            if let Some(text) = eval {
                std::fs::write(d.join(dir).join("eval.csv"), text).unwrap();
            }
        }
        std::fs::write(
            d.join("lvm/seed-0/curve.csv"),
            "env_step,wall_time_s,episode,return,length,mean_abs_lateral_error_m,terminated\n\
             60,2.5,0,1,60,0.1,0\n120,4,1,1,60,0.1,1\n",
        )
        .unwrap();
        std::fs::write(
            d.join("lvm/seed-0/train.csv"),
            "update,env_step,loss_model\n4,60,1\n9,120,inf\n",
        )
        .unwrap();
        let jobs = [
            job("lvm/seed-0", 0),
            job("lvm/seed-1", 1),
            job("lvm/seed-2", 2),
        ];
        let loaded = load(d, &jobs).unwrap();
        assert_eq!(loaded.jobs.len(), 1);
        assert_eq!(loaded.jobs[0].evals[0].return_mean, 5.0);
        assert_eq!(
            loaded.jobs[0].throughput,
            Some(Throughput {
                env_steps: 120,
                updates: 9,
                wall_s: 4.0
            })
        );
        assert_eq!(
            loaded.missing,
            vec![
                ("lvm/seed-1".to_string(), Missing::NoEvalRows),
                ("lvm/seed-2".to_string(), Missing::NoEvalCsv)
            ]
        );
        let bad: Vec<(bool, &str)> = loaded
            .non_finite
            .iter()
            .map(|b| (b.file.ends_with("eval.csv"), b.column.as_str()))
            .collect();
        assert_eq!(
            bad,
            vec![(true, "lateral_error_mean_m"), (false, "loss_model")]
        );
    }

    #[test]
    fn a_torn_eval_csv_is_an_error_naming_it() {
        let tmp = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(tmp.path().join("lvm/seed-0")).unwrap();
        std::fs::write(
            tmp.path().join("lvm/seed-0/eval.csv"),
            format!("{EVAL_HEADER}100,2,5,0,1"),
        )
        .unwrap();
        let e = load(tmp.path(), &[job("lvm/seed-0", 0)]).err().unwrap();
        assert!(e.to_string().contains("eval.csv line 2: torn"), "{e}");
    }
}
