//! The runs one report reads: its own, and those given with `--with`, from which it borrows
//! every algorithm and variant that its own run lacks. An ablation run then reports its
//! variants beside the reference run's baselines without training them again.
//!
//! A tagged run (`--with TAG=DIR`) lends all its jobs instead, each labelled `LABEL@TAG`
//! (`lvm@fp32`), so that a run of the same algorithms, an older reference run or one at
//! another precision, stands row by row and seed by seed beside this one's.
//!
//! Borrowing is only allowed between runs whose figures mean the same thing: the same preset,
//! evaluation protocol, observation, render adapter and scenario texts. Anything else is an
//! error naming the setting and both values.

use crate::run::plan::{Job, Plan, RunFile};
use anyhow::{bail, Result};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// One run's part of the report.
pub struct Source {
    pub dir: PathBuf,
    pub file: RunFile,
    /// The jobs the report takes from it: all of the report's own run, and of a `--with` run
    /// those whose label the runs before it do not have.
    pub jobs: Vec<Job>,
    /// Whether this is a `--with` run.
    pub borrowed: bool,
    /// The tag of a `--with TAG=DIR` run, whose labels all end in `@TAG`.
    pub tag: Option<String>,
}

impl Source {
    /// A job folder as the report shows it: relative for the report's own run, under its run
    /// directory for a borrowed one.
    pub fn shown(&self, job_dir: &str) -> String {
        if self.borrowed {
            format!("{}/{job_dir}", self.dir.display())
        } else {
            job_dir.to_string()
        }
    }

    /// The labels (algorithms, variants) taken from this run, in plan order.
    pub fn labels(&self) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for label in self.jobs.iter().map(Job::label) {
            if !out.contains(&label) {
                out.push(label);
            }
        }
        out
    }

    /// The run's `--variant`s that this report shows, named as it shows them.
    pub fn variants(&self) -> Vec<crate::run::plan::variant::Variant> {
        let labels = self.labels();
        self.file
            .plan
            .variants
            .iter()
            .map(|v| {
                let mut v = v.clone();
                if let Some(tag) = &self.tag {
                    v.name = format!("{}@{tag}", v.name);
                }
                v
            })
            .filter(|v| labels.contains(&v.name))
            .collect()
    }
}

/// One `--with` argument: a run directory, with or without a tag.
#[derive(Clone, Debug, PartialEq)]
pub struct With {
    pub dir: PathBuf,
    pub tag: Option<String>,
}

impl With {
    /// `DIR`, or `TAG=DIR` where TAG is letters, digits, `_`, `-` and `.`. An existing
    /// directory whose own name looks like `TAG=...` is taken as a directory.
    pub fn parse(arg: &str) -> Result<With, String> {
        let untagged = With {
            dir: PathBuf::from(arg),
            tag: None,
        };
        let Some((tag, dir)) = arg.split_once('=') else {
            return Ok(untagged);
        };
        let tag_like = !tag.is_empty()
            && tag
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'));
        if !tag_like || Path::new(arg).exists() {
            return Ok(untagged);
        }
        if dir.is_empty() {
            return Err(format!("`{arg}`: no run directory after `{tag}=`"));
        }
        Ok(With {
            dir: PathBuf::from(dir),
            tag: Some(tag.to_string()),
        })
    }
}

/// The report's own run (first), then each `--with` run with the jobs it lends.
pub fn read(dir: &Path, with: &[With]) -> Result<Vec<Source>> {
    let file = RunFile::read(dir)?;
    let mut taken: BTreeSet<(String, String)> = file.plan.jobs.iter().map(key).collect();
    let mut sources = vec![Source {
        dir: dir.to_path_buf(),
        jobs: file.plan.jobs.clone(),
        file,
        borrowed: false,
        tag: None,
    }];
    for With { dir: other, tag } in with {
        if same_dir(dir, other) {
            bail!("--with {}: that is the run being reported", other.display());
        }
        let file = RunFile::read(other)?;
        comparable(&sources[0].file.plan, dir, &file.plan, other)?;
        let jobs: Vec<Job> = match tag {
            Some(tag) => tagged(&file.plan.jobs, tag, &taken, other)?,
            None => file
                .plan
                .jobs
                .iter()
                .filter(|j| !taken.contains(&key(j)))
                .cloned()
                .collect(),
        };
        if jobs.is_empty() {
            bail!(
                "--with {}: it has no algorithm or variant that the runs before it lack, so it \
                 would add nothing to the report (to set a run of the same algorithms beside \
                 this one, tag it: `--with TAG={}`)",
                other.display(),
                other.display()
            );
        }
        taken.extend(jobs.iter().map(key));
        sources.push(Source {
            dir: other.to_path_buf(),
            file,
            jobs,
            borrowed: true,
            tag: tag.clone(),
        });
    }
    Ok(sources)
}

/// Every job of a tagged run, labelled `LABEL@TAG`; a label that an earlier run already has
/// is an error (the same tag given twice, say).
fn tagged(
    jobs: &[Job],
    tag: &str,
    taken: &BTreeSet<(String, String)>,
    other: &Path,
) -> Result<Vec<Job>> {
    let mut out = Vec::with_capacity(jobs.len());
    for job in jobs {
        let mut job = job.clone();
        job.variant = Some(format!("{}@{tag}", job.label()));
        if taken.contains(&key(&job)) {
            bail!(
                "--with {tag}={}: the label `{}` is already in the report; give each tagged \
                 run its own tag",
                other.display(),
                job.label()
            );
        }
        out.push(job);
    }
    Ok(out)
}

/// What a job is reported as: its scenario and label.
fn key(job: &Job) -> (String, String) {
    (job.scenario.clone(), job.label())
}

fn same_dir(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}

/// Fails, naming the setting and both values, unless `other`'s figures can stand beside
/// `own`'s: the settings that decide what an evaluation point measures, and the same text for
/// every scenario that `other` lends jobs of.
fn comparable(own: &Plan, own_dir: &Path, other: &Plan, other_dir: &Path) -> Result<()> {
    let settings = |p: &Plan| {
        let h = &p.harness;
        [
            ("--preset", p.preset.to_string()),
            ("run.steps", h.steps.to_string()),
            ("run.action_repeat", h.action_repeat.to_string()),
            ("run.eval_every", h.eval_every.to_string()),
            ("run.eval_episodes", h.eval_episodes.to_string()),
            ("run.obs", format!("{:?}", h.obs).to_lowercase()),
            (
                "run.render_adapter",
                format!("{:?}", h.render_adapter).to_lowercase(),
            ),
        ]
    };
    for ((name, mine), (_, theirs)) in settings(own).into_iter().zip(settings(other)) {
        if mine != theirs {
            bail!(
                "--with {}: its {name} is {theirs}, {}'s is {mine}; a report compares only \
                 runs of the same settings",
                other_dir.display(),
                own_dir.display()
            );
        }
    }
    for (name, entry) in &other.scenarios {
        match own.scenarios.get(name) {
            Some(mine) if mine == entry => {}
            Some(_) => bail!(
                "--with {}: its scenario `{name}` is not the text that {} ran under that name",
                other_dir.display(),
                own_dir.display()
            ),
            None => bail!(
                "--with {}: it ran scenario `{name}`, which {} did not",
                other_dir.display(),
                own_dir.display()
            ),
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::With;
    use std::path::PathBuf;

    #[test]
    fn a_with_argument_is_a_directory_or_a_tag_and_a_directory() {
        let parse = |a: &str| With::parse(a).unwrap();
        assert_eq!(parse("runs/old").tag, None);
        assert_eq!(
            parse("fp32=runs/old"),
            With {
                dir: PathBuf::from("runs/old"),
                tag: Some("fp32".into()),
            }
        );
        // Not a tag: a path with `=` past its first component, or an odd character before it.
        assert_eq!(parse("runs/a=b").tag, None);
        assert_eq!(parse("a b=c").tag, None);
        assert!(With::parse("fp32=")
            .unwrap_err()
            .contains("no run directory"));
    }
}
