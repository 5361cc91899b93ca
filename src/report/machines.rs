//! The machines the compared jobs ran on, from each job's `machine.toml` (else its run's
//! `[machine]`). Two things differ between machines and change what a comparison means:
//! - the render adapter: frames, and so learning, differ between adapters and drivers
//!   (`sim::render::adapter`), so mixing them is a warning;
//! - the CPU: libtorch picks its kernels by CPU features, so the same seed and config train
//!   differently on two CPUs. Statistics across seeds stay comparable, but a variant's seed
//!   set against its algorithm's same seed is then two different trainings, which the paired
//!   table marks.

use super::sources::Source;
use crate::machine::{JobMachines, Machine};
use std::collections::{BTreeMap, BTreeSet};

/// One job's machines, as keys that are equal where the results are promised to be.
struct JobKeys {
    shown: String,
    label: String,
    adapters: BTreeSet<String>,
    cpus: BTreeSet<String>,
}

/// Every job the report takes, by (scenario, label, seed).
pub struct JobMachineKeys {
    jobs: BTreeMap<(String, String, u64), JobKeys>,
}

impl JobMachineKeys {
    pub fn of_sources(sources: &[Source]) -> JobMachineKeys {
        let mut jobs = BTreeMap::new();
        for source in sources {
            let run_machine: Vec<Machine> = source.file.machine.iter().cloned().collect();
            for job in &source.jobs {
                let machines = match JobMachines::read(&source.dir.join(&job.dir)) {
                    Ok(Some(m)) => m.sessions,
                    _ => run_machine.clone(),
                };
                let keys = JobKeys {
                    shown: source.shown(&job.dir),
                    label: job.label(),
                    adapters: machines
                        .iter()
                        .filter_map(|m| m.render_adapter.as_ref().map(|a| a.pixel_key()))
                        .collect(),
                    cpus: machines.iter().map(Machine::kernel_key).collect(),
                };
                jobs.insert((job.scenario.clone(), job.label(), job.seed), keys);
            }
        }
        JobMachineKeys { jobs }
    }

    /// A warning naming the adapters and their jobs when the jobs were drawn by more than one
    /// adapter; `None` when they agree or nothing was recorded.
    pub fn adapter_warning(&self) -> Option<String> {
        let mut by_adapter: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
        for job in self.jobs.values() {
            for adapter in &job.adapters {
                by_adapter.entry(adapter).or_default().push(&job.shown);
            }
        }
        if by_adapter.len() < 2 {
            return None;
        }
        let list: Vec<String> = by_adapter
            .iter()
            .map(|(adapter, jobs)| format!("{adapter} ({})", jobs.join(", ")))
            .collect();
        Some(format!(
            "the jobs compared here were drawn by different render adapters, so their camera \
             frames differ: {}",
            list.join("; ")
        ))
    }

    /// A note naming each CPU and the labels whose jobs ran on it, when there is more than
    /// one; `None` when they agree or nothing was recorded.
    pub fn cpu_note(&self) -> Option<String> {
        let mut by_cpu: BTreeMap<&str, BTreeMap<&str, usize>> = BTreeMap::new();
        for job in self.jobs.values() {
            for cpu in &job.cpus {
                *by_cpu
                    .entry(cpu)
                    .or_default()
                    .entry(&job.label)
                    .or_default() += 1;
            }
        }
        if by_cpu.len() < 2 {
            return None;
        }
        let list: Vec<String> = by_cpu
            .iter()
            .map(|(cpu, labels)| {
                let labels: Vec<String> = labels
                    .iter()
                    .map(|(label, n)| format!("`{label}` ({n} job{})", plural(*n)))
                    .collect();
                format!("{cpu}: {}", labels.join(", "))
            })
            .collect();
        Some(format!(
            "the jobs compared here ran on more than one CPU, and libtorch picks its kernels by \
             CPU, so the same seed and config do not train the same way on each. Statistics \
             across seeds compare as usual; a seed set against the same seed run on another \
             CPU is a second training of that seed, not a paired one. {}",
            list.join("; ")
        ))
    }

    /// Whether the jobs of `a` and `b` at (scenario, seed) ran on CPUs known to differ.
    pub fn cpus_differ(&self, scenario: &str, a: &str, b: &str, seed: u64) -> bool {
        let cpus = |label: &str| {
            self.jobs
                .get(&(scenario.to_string(), label.to_string(), seed))
                .map(|j| &j.cpus)
        };
        match (cpus(a), cpus(b)) {
            (Some(x), Some(y)) if !x.is_empty() && !y.is_empty() => x != y,
            _ => false,
        }
    }

    /// No jobs: nothing differs (for tests of the stages after this one).
    #[cfg(test)]
    pub fn none() -> JobMachineKeys {
        JobMachineKeys {
            jobs: BTreeMap::new(),
        }
    }

    /// One job's CPU, for tests of the stages after this one.
    #[cfg(test)]
    pub fn with_cpu(mut self, scenario: &str, label: &str, seed: u64, cpu: &str) -> Self {
        self.jobs.insert(
            (scenario.to_string(), label.to_string(), seed),
            JobKeys {
                shown: format!("{label}/seed-{seed}"),
                label: label.to_string(),
                adapters: BTreeSet::new(),
                cpus: [cpu.to_string()].into(),
            },
        );
        self
    }
}

fn plural(n: usize) -> &'static str {
    if n == 1 {
        ""
    } else {
        "s"
    }
}
