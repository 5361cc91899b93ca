//! A report on a run whose jobs are not all finished (some still running, failed, or not yet
//! started on Slurm): which jobs are unfinished, a notice for the top of `summary.md` and for
//! stderr, and the marks that label those jobs' figures as interim (their "final" evaluation
//! is only their latest so far).

use crate::run::launch::resume;
use anyhow::Result;
use std::collections::BTreeSet;

#[derive(Debug)]
pub struct Interim {
    /// (scenario, label, seed) of each unfinished job.
    jobs: BTreeSet<(String, String, u64)>,
    /// Their folders, for the notice.
    dirs: Vec<String>,
    total: usize,
}

impl Interim {
    /// A run whose jobs have all finished.
    pub const fn none() -> Interim {
        Interim {
            jobs: BTreeSet::new(),
            dirs: Vec::new(),
            total: 0,
        }
    }

    /// The unfinished jobs among those that the report takes from each run.
    pub fn of_sources(sources: &[super::sources::Source]) -> Result<Interim> {
        let mut out = Interim::none();
        for source in sources {
            out.total += source.jobs.len();
            for job in &source.jobs {
                let steps = source.file.plan.harness.steps;
                let dir = source.dir.join(&job.dir);
                let shown = if !resume::finished_as_shown(&dir, steps)? {
                    source.shown(&job.dir)
                } else if !resume::final_evaluation_written(&dir, steps)? {
                    // Finished, but its evaluation at the planned last step is gone (a line
                    // deleted, say): its latest evaluation is not its final one.
                    format!(
                        "{} (its eval.csv lacks the final evaluation, at env step {steps})",
                        source.shown(&job.dir)
                    )
                } else {
                    continue;
                };
                out.jobs
                    .insert((job.scenario.clone(), job.label(), job.seed));
                out.dirs.push(shown);
            }
        }
        Ok(out)
    }

    /// The notice, empty when every job has finished.
    pub fn notice(&self) -> String {
        if self.dirs.is_empty() {
            return String::new();
        }
        format!(
            "**Partial run: {} of {} jobs are unfinished** ({}). Their figures below are \
             interim, from their latest evaluation so far, and are marked *(interim)*; \
             `bench status` says where each job stands.\n\n",
            self.dirs.len(),
            self.total,
            self.dirs.join(", ")
        )
    }

    /// Whether the job of (scenario, label, seed) is unfinished.
    pub fn unfinished(&self, scenario: &str, algo: &str, seed: u64) -> bool {
        self.jobs
            .contains(&(scenario.to_string(), algo.to_string(), seed))
    }

    /// ` (interim)` after a seed's figures when that job is unfinished.
    pub fn seed_mark(&self, scenario: &str, algo: &str, seed: u64) -> &'static str {
        if self.unfinished(scenario, algo, seed) {
            " (interim)"
        } else {
            ""
        }
    }

    /// ` (interim)` after an algorithm's figures when any of its seeds is unfinished.
    pub fn group_mark(&self, scenario: &str, algo: &str) -> &'static str {
        if self.jobs.iter().any(|(s, a, _)| s == scenario && a == algo) {
            " (interim)"
        } else {
            ""
        }
    }
}
