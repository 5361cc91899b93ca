//! Files of a checkpoint directory: safetensors for weights and optimiser moments, JSON for
//! RNG states and counters, TOML for the config.

use crate::error::{io_err, AgentError, Result};
use serde::{de::DeserializeOwned, Serialize};
use std::path::Path;

pub fn save_json<T: Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value).map_err(|e| AgentError::Checkpoint {
        path: path.into(),
        reason: e.to_string(),
    })?;
    std::fs::write(path, text).map_err(io_err(path))
}

pub fn load_json<T: DeserializeOwned>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(io_err(path))?;
    serde_json::from_str(&text).map_err(|e| AgentError::Checkpoint {
        path: path.into(),
        reason: e.to_string(),
    })
}

/// A resolved config as a checkpoint's `config.toml` records it. The whole config
/// (`AgentConfig`) implements it, so that the shell saves and compares it without knowing
/// every algorithm.
pub trait SavedConfig: Send + Sync {
    fn to_toml(&self) -> Result<String>;

    /// Whether `text`, a saved `config.toml`, reads as this config (unreadable or invalid
    /// text is an error).
    fn same_as(&self, text: &str) -> Result<bool>;

    /// The settings in which `text` differs from this config, as `key (saved X, now Y)`, for
    /// the refusal to say which.
    fn differences(&self, _text: &str) -> Vec<String> {
        Vec::new()
    }
}

pub fn save_config(dir: &Path, cfg: &dyn SavedConfig) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let path = dir.join("config.toml");
    std::fs::write(&path, cfg.to_toml()?).map_err(io_err(&path))
}

/// Refuses a checkpoint written by a differently configured agent.
pub fn check_config(dir: &Path, cfg: &dyn SavedConfig) -> Result<()> {
    let path = dir.join("config.toml");
    let text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
    if !cfg.same_as(&text)? {
        let differs = cfg.differences(&text);
        let which = if differs.is_empty() {
            String::new()
        } else {
            format!(": {}", differs.join(", "))
        };
        return Err(AgentError::Checkpoint {
            path,
            reason: format!("written by an agent with another config{which}"),
        });
    }
    Ok(())
}

pub fn load_vars(vs: &mut tch::nn::VarStore, path: &Path) -> Result<()> {
    if !path.exists() {
        return Err(AgentError::Checkpoint {
            path: path.into(),
            reason: "missing".into(),
        });
    }
    Ok(vs.load(path)?)
}
