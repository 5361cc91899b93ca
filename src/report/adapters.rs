//! The report's check that every job it compares was drawn by the same render adapter:
//! frames, and so learning, differ between adapters and drivers (`sim::render::adapter`).

use crate::machine::JobMachines;
use crate::run::plan::RunFile;
use std::collections::BTreeMap;
use std::path::Path;

/// A warning naming the adapters and their jobs when the jobs of `file` in `dir` were drawn
/// by more than one adapter (each job's `machine.toml`, else the run's `[machine]`); `None`
/// when they agree or nothing was recorded.
pub fn adapter_warning(dir: &Path, file: &RunFile) -> Option<String> {
    let run_adapter = file
        .machine
        .as_ref()
        .and_then(|m| m.render_adapter.as_ref())
        .map(|a| a.pixel_key());
    let mut by_adapter: BTreeMap<String, Vec<&str>> = BTreeMap::new();
    for job in &file.plan.jobs {
        let keys: Vec<String> = match JobMachines::read(&dir.join(&job.dir)) {
            Ok(Some(m)) => m
                .sessions
                .iter()
                .filter_map(|s| s.render_adapter.as_ref().map(|a| a.pixel_key()))
                .collect(),
            _ => run_adapter.iter().cloned().collect(),
        };
        for k in keys {
            let jobs = by_adapter.entry(k).or_default();
            if !jobs.contains(&job.dir.as_str()) {
                jobs.push(&job.dir);
            }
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
