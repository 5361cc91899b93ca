//! Which file a scenario name means, and loading it.
//!
//! A name `NAME` is looked up as `scenarios/NAME.toml` under the current directory (the
//! user's own scenarios), then in the shipped `scenarios/` folder, then among the copies
//! compiled into the binary. A versioned id `NAME-vN` loads `NAME` and must match its `id`
//! exactly: `ring-v7` is refused, not quietly read as `ring-v1`.

use super::errors::ScenarioError;
use super::schema::{LoadedScenario, Scenario};
use std::path::{Path, PathBuf};

/// The scenario that `--scenario` defaults to.
pub const DEFAULT_SCENARIO: &str = "ring";

/// Scenarios compiled into the binary, so that the default task works from any directory.
/// The files on disk in `scenarios/` take precedence, so edits show without a rebuild.
pub(super) const EMBEDDED: &[(&str, &str)] = &[
    ("ring", include_str!("../../../scenarios/ring.toml")),
    ("oval", include_str!("../../../scenarios/oval.toml")),
    ("s-bends", include_str!("../../../scenarios/s-bends.toml")),
    ("hairpin", include_str!("../../../scenarios/hairpin.toml")),
    (
        "ring-night",
        include_str!("../../../scenarios/ring-night.toml"),
    ),
    (
        "ring-dense-city",
        include_str!("../../../scenarios/ring-dense-city.toml"),
    ),
    (
        "ring-obstacles",
        include_str!("../../../scenarios/ring-obstacles.toml"),
    ),
];

/// `scenarios/` of the current directory, searched before the shipped folder.
const LOCAL_DIR: &str = "scenarios";

/// The folder of shipped scenario files (`scenarios/` at the repository root).
pub fn scenarios_dir() -> PathBuf {
    // The parent of the crate folder, not `sim/..`, so that sources print as clean paths.
    let sim = Path::new(env!("CARGO_MANIFEST_DIR"));
    sim.parent().unwrap_or(sim).join("scenarios")
}

/// The folders searched for `NAME.toml`, in order.
fn search_dirs() -> [PathBuf; 2] {
    [PathBuf::from(LOCAL_DIR), scenarios_dir()]
}

/// Names of the registered scenarios: the embedded ones plus every `*.toml` in the current
/// directory's `scenarios/` and in the shipped folder.
pub fn registered_names() -> Vec<String> {
    let mut names: Vec<String> = EMBEDDED.iter().map(|(n, _)| n.to_string()).collect();
    for dir in search_dirs() {
        let Ok(entries) = std::fs::read_dir(dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if path.extension().is_some_and(|e| e == "toml") {
                if let Some(stem) = path.file_stem().and_then(|s| s.to_str()) {
                    names.push(stem.to_string());
                }
            }
        }
    }
    names.sort();
    names.dedup();
    names
}

/// Loads a scenario by registered name (`ring`), versioned id (`ring-v1`) or file path.
pub fn load(name_or_path: &str) -> Result<LoadedScenario, ScenarioError> {
    let path = Path::new(name_or_path);
    if name_or_path.ends_with(".toml") || path.components().count() > 1 {
        return load_file(path);
    }
    if let Some(found) = find_named(name_or_path) {
        return found;
    }
    if let Some(name) = versioned_name(name_or_path) {
        if let Some(found) = find_named(name) {
            let loaded = found?;
            if loaded.scenario.id == name_or_path {
                return Ok(loaded);
            }
            return Err(ScenarioError::UnknownVersion {
                id: name_or_path.to_string(),
                name: name.to_string(),
                file: loaded.source,
                found: loaded.scenario.id,
                available: versions_of(name).join(", "),
            });
        }
    }
    if path.is_file() {
        return load_file(path);
    }
    Err(ScenarioError::Unknown {
        name: name_or_path.to_string(),
        known: registered_names().join(", "),
    })
}

/// The registered scenario called `name`, from the first place that has it.
fn find_named(name: &str) -> Option<Result<LoadedScenario, ScenarioError>> {
    for dir in search_dirs() {
        let file = dir.join(format!("{name}.toml"));
        if file.is_file() {
            return Some(load_file(&file));
        }
    }
    let (n, text) = EMBEDDED.iter().find(|(n, _)| *n == name)?;
    let source = format!("embedded:{n}.toml");
    Some(
        Scenario::from_toml(text, &source).map(|scenario| LoadedScenario {
            scenario,
            source,
            text: text.to_string(),
        }),
    )
}

/// `NAME` of a versioned id `NAME-vN`.
fn versioned_name(id: &str) -> Option<&str> {
    match id.rsplit_once("-v") {
        Some((base, v)) if !v.is_empty() && v.chars().all(|c| c.is_ascii_digit()) => Some(base),
        _ => None,
    }
}

/// The ids `NAME-vN` that registered, valid scenarios declare, sorted.
fn versions_of(name: &str) -> Vec<String> {
    let mut ids: Vec<String> = registered_names()
        .iter()
        .filter_map(|n| find_named(n)?.ok())
        .map(|l| l.scenario.id)
        .filter(|id| versioned_name(id) == Some(name))
        .collect();
    ids.sort();
    ids.dedup();
    ids
}

/// Loads and validates one scenario file.
pub fn load_file(path: &Path) -> Result<LoadedScenario, ScenarioError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Io {
        file: file.clone(),
        reason: e.to_string(),
    })?;
    let scenario = Scenario::from_toml(&text, &file)?;
    Ok(LoadedScenario {
        scenario,
        source: file,
        text,
    })
}

impl Scenario {
    /// The paper's ring, embedded in the binary.
    pub fn ring() -> Scenario {
        load(DEFAULT_SCENARIO)
            .expect("the embedded ring scenario is valid")
            .scenario
    }
}
