//! The machine a result was made on, for the record: `[machine]` in `run.toml`, each job's
//! `machine.toml`, the `machine` object of every `bench perf` JSON line and `bench doctor`.
//! Identical results are only promised for identical values of these fields (and precision,
//! where the agents have a choice of it).

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use sim::render::AdapterRecord;
use std::path::Path;

/// The CPU features that decide which libtorch kernels run.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CpuFlags {
    pub avx2: bool,
    pub avx512f: bool,
    /// AVX512-BF16 (`avx512_bf16`): bf16 dot products.
    pub avx512_bf16: bool,
    /// AMX tiles with bf16 (`amx_bf16`): oneDNN's fastest bf16 matmuls and convolutions.
    pub amx_bf16: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Machine {
    /// `model name` of /proc/cpuinfo.
    pub cpu_model: String,
    /// Cores this process may use.
    pub cores: usize,
    /// libtorch intra-op threads (per job in a run).
    pub threads: i32,
    /// `cpu` or `cuda:N`.
    pub torch_device: String,
    /// Why no adapter could be opened.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub render_error: Option<String>,
    // Tables after the plain values, as TOML wants them.
    pub cpu_flags: CpuFlags,
    /// The adapter that draws the camera; absent where none could be opened.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub render_adapter: Option<AdapterRecord>,
}

/// The threads this process may run at once (1 where the OS cannot say).
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// Model name and flags of the first CPU in /proc/cpuinfo (`unknown` and none elsewhere).
pub fn cpu() -> (String, CpuFlags) {
    let text = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let field = |name: &str| {
        text.lines()
            .find(|l| l.split(':').next().is_some_and(|k| k.trim() == name))
            .and_then(|l| l.split_once(':'))
            .map(|(_, v)| v.trim().to_string())
    };
    let model = field("model name").unwrap_or_else(|| "unknown".into());
    let flags = field("flags").unwrap_or_default();
    let has = |f: &str| flags.split_whitespace().any(|x| x == f);
    let cpu_flags = CpuFlags {
        avx2: has("avx2"),
        avx512f: has("avx512f"),
        avx512_bf16: has("avx512_bf16"),
        amx_bf16: has("amx_bf16"),
    };
    (model, cpu_flags)
}

impl Machine {
    /// This machine; `render` opens the render device (this process's adapter choice) to
    /// name it.
    pub fn probe(threads: i32, torch_device: &str, render: bool) -> Machine {
        let (cpu_model, cpu_flags) = cpu();
        let (render_adapter, render_error) = if render {
            match sim::render::gpu() {
                Ok(g) => (Some(g.record.clone()), None),
                Err(e) => (None, Some(e.to_string())),
            }
        } else {
            (None, None)
        };
        Machine {
            cpu_model,
            cpu_flags,
            cores: cores(),
            threads,
            torch_device: torch_device.to_string(),
            render_adapter,
            render_error,
        }
    }

    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or(serde_json::Value::Null)
    }

    /// What decides which libtorch kernels a job runs: the CPU, its features and the torch
    /// device (`AMD EPYC (AVX2, no AVX-512, no AVX512-BF16, no AMX-BF16; cpu)`). Cores are
    /// left out: a job fixes its thread count.
    pub fn kernel_key(&self) -> String {
        let has = |b: bool, name: &str| {
            if b {
                name.to_string()
            } else {
                format!("no {name}")
            }
        };
        format!(
            "{} ({}, {}, {}, {}; {})",
            self.cpu_model,
            has(self.cpu_flags.avx2, "AVX2"),
            has(self.cpu_flags.avx512f, "AVX-512"),
            has(self.cpu_flags.avx512_bf16, "AVX512-BF16"),
            has(self.cpu_flags.amx_bf16, "AMX-BF16"),
            self.torch_device
        )
    }

    /// `Intel Xeon ..., AMX-BF16 yes, AVX512-BF16 yes`.
    pub fn describe_cpu(&self) -> String {
        let yes = |b: bool| if b { "yes" } else { "no" };
        format!(
            "{} ({} cores; AVX2 {}, AVX-512 {}, AVX512-BF16 {}, AMX-BF16 {})",
            self.cpu_model,
            self.cores,
            yes(self.cpu_flags.avx2),
            yes(self.cpu_flags.avx512f),
            yes(self.cpu_flags.avx512_bf16),
            yes(self.cpu_flags.amx_bf16)
        )
    }
}

/// The per-job record `JOB/machine.toml`: every machine (and adapter) a worker of the job ran
/// on, oldest first, one entry per change. Jobs of one run may run on several machines
/// (resumed elsewhere, or spread by a scheduler), so the report compares these.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JobMachines {
    pub sessions: Vec<Machine>,
}

pub const JOB_FILE: &str = "machine.toml";

impl JobMachines {
    pub fn read(job_dir: &Path) -> Result<Option<JobMachines>> {
        let path = job_dir.join(JOB_FILE);
        if !path.is_file() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        toml::from_str(&text)
            .map(Some)
            .with_context(|| format!("parsing {}", path.display()))
    }

    /// Adds `now` unless it is the machine of the last session; warns when the adapter that
    /// draws the pixels changed within the job.
    pub fn record(job_dir: &Path, job: &str, now: &Machine) -> Result<()> {
        let mut all = JobMachines::read(job_dir)?.unwrap_or_default();
        if let Some(last) = all.sessions.last() {
            if last == now {
                return Ok(());
            }
            let key = |m: &Machine| m.render_adapter.as_ref().map(AdapterRecord::pixel_key);
            if key(last) != key(now) {
                log::warn!(
                    "{job}: earlier parts of this job were drawn by another render adapter \
                     ({}); from here on: {}",
                    key(last).unwrap_or_else(|| "none".into()),
                    key(now).unwrap_or_else(|| "none".into())
                );
            }
        }
        all.sessions.push(now.clone());
        let text = toml::to_string(&all).context("serialising machine.toml")?;
        crate::io::write_text_atomically(&job_dir.join(JOB_FILE), &text)
    }
}
