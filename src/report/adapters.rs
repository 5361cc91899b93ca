//! The report's check that every job it compares was drawn by the same render adapter:
//! frames, and so learning, differ between adapters and drivers (`sim::render::adapter`).

use super::sources::Source;
use crate::machine::JobMachines;
use std::collections::BTreeMap;

/// A warning naming the adapters and their jobs when the jobs the report takes from
/// `sources` were drawn by more than one adapter (each job's `machine.toml`, else its run's
/// `[machine]`); `None` when they agree or nothing was recorded.
pub fn adapter_warning(sources: &[Source]) -> Option<String> {
    let mut by_adapter: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for source in sources {
        let run_adapter = source
            .file
            .machine
            .as_ref()
            .and_then(|m| m.render_adapter.as_ref())
            .map(|a| a.pixel_key());
        for job in &source.jobs {
            let keys: Vec<String> = match JobMachines::read(&source.dir.join(&job.dir)) {
                Ok(Some(m)) => m
                    .sessions
                    .iter()
                    .filter_map(|s| s.render_adapter.as_ref().map(|a| a.pixel_key()))
                    .collect(),
                _ => run_adapter.iter().cloned().collect(),
            };
            let shown = source.shown(&job.dir);
            for k in keys {
                let jobs = by_adapter.entry(k).or_default();
                if !jobs.contains(&shown) {
                    jobs.push(shown.clone());
                }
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
