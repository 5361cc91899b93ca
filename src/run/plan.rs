//! What a `bench run` will do, resolved once and written to `run.toml`: the harness schedule,
//! one agent config per algorithm, the scenarios' texts, and the jobs (algorithm × scenario ×
//! seed). Workers read their job back from this file, so a job depends only on `run.toml`.
//! The first stage of `bench run`: the command line (`args`) through the one route of
//! settings (`settings`) into a plan (`resolve`).

pub mod args;
pub mod precision;
pub mod recorded;
pub mod resolve;
pub mod settings;
pub mod variant;

use agents::config::{AgentConfig, Algo, Preset};
use agents::ranges::{at_least, Setting};
use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The harness's own schedule (the agents' update schedule lives in `AgentConfig::train`).
/// Set with `--set run.KEY=VALUE`; `--steps` sets `run.steps`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HarnessConfig {
    /// Env steps (control steps of 0.05 s, counting repeats) per job.
    pub steps: u64,
    /// Each agent action is applied this many env steps, rewards summed (1 = the paper's
    /// 0.05 s decision step).
    pub action_repeat: u32,
    /// Evaluate at the first episode end after every multiple of this many env steps, and at
    /// the end.
    pub eval_every: u64,
    /// Episodes per evaluation (the README's evaluation protocol: 20).
    pub eval_episodes: u32,
    /// Checkpoint at the first episode end after every multiple of this many env steps.
    pub checkpoint_every: u64,
    /// A `train.csv` row (mean over the updates since the last row) every this many env steps.
    pub log_every: u64,
    /// What a NaN or ±inf in a loss or gradient does (see [`OnNonFinite`]).
    #[serde(default)]
    pub on_nonfinite: OnNonFinite,
    /// Which adapter draws the camera (`software`, Mesa lavapipe, unless chosen): pixels, and
    /// so results, are only identical for one adapter and driver.
    #[serde(default)]
    pub render_adapter: sim::render::AdapterChoice,
    /// What the agent observes (see [`ObsMode`]): `run.obs = "state"` trains without pixels.
    #[serde(default)]
    pub obs: ObsMode,
    /// TensorBoard event files of every job as it trains, in the run's `tb/` tree
    /// (docs/tensorboard.md); `false` writes none. Absent in runs made before it: on.
    #[serde(default = "on")]
    pub tensorboard: bool,
    /// Test hook: a NaN in the loss of `inject_nan_into` at the N-th update (from 1,
    /// pretraining counted), to exercise `on_nonfinite`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inject_nan_at_update: Option<u64>,
    /// The component `inject_nan_at_update` poisons: world_model (latent_model for SLAC),
    /// actor, critic1, critic2.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inject_nan_into: Option<String>,
}

fn on() -> bool {
    true
}

/// What the harness does when an update meets a NaN or ±inf (the agents detect it at the
/// loss or gradient where it appears, before the optimiser step).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OnNonFinite {
    /// Stop the job with the component named; its last checkpoint (all finite) is kept.
    #[default]
    Stop,
    /// Drop the update (the offending component's step is not taken; an earlier component's
    /// step within the same update may already be), count it in `skipped_updates`, go on.
    Skip,
}

/// What the agent observes of each step: the simulator's [`sim::ObsMode`] (serde names
/// `image` and `state`; its `Both` is the Python binding's alone). With `State`, LVM and
/// Dreamer learn the state vector with an MLP encoder and decoder, much cheaper than pixels;
/// SLAC refuses it.
pub use sim::ObsMode;

/// The agents' observation spec for `mode`.
pub fn obs_spec(mode: ObsMode) -> agents::ObsSpec {
    match mode {
        ObsMode::Image => agents::ObsSpec::default(),
        ObsMode::State => agents::ObsSpec::state_only(sim::env::STATE_NAMES.len()),
        ObsMode::Both => unreachable!("`run.obs` cannot name both (serde skips it)"),
    }
}

impl HarnessConfig {
    /// The guard settings every preset shares.
    const GUARDS: HarnessConfig = HarnessConfig {
        steps: 0,
        action_repeat: 0,
        eval_every: 0,
        eval_episodes: 0,
        checkpoint_every: 0,
        log_every: 0,
        on_nonfinite: OnNonFinite::Stop,
        render_adapter: sim::render::AdapterChoice::Software,
        obs: ObsMode::Image,
        tensorboard: true,
        inject_nan_at_update: None,
        inject_nan_into: None,
    };

    pub fn preset(preset: Preset) -> HarnessConfig {
        match preset {
            Preset::Paper => HarnessConfig {
                steps: 500_000,
                action_repeat: 1,
                eval_every: 10_000,
                eval_episodes: 20,
                checkpoint_every: 10_000,
                log_every: 1_000,
                ..Self::GUARDS
            },
            // The honest small-scale paper experiment (results/reference/ring-cpu): 20k env
            // steps, action repeat 2 (Dreamer's), an evaluation every 2.5k steps so that the
            // last third of training holds three of them.
            Preset::Cpu => HarnessConfig {
                steps: 20_000,
                action_repeat: 2,
                eval_every: 2_500,
                eval_episodes: 20,
                checkpoint_every: 2_500,
                log_every: 1_000,
                ..Self::GUARDS
            },
            // Seconds, for tests: not a measurement (2 eval episodes, not 20).
            Preset::Smoke => HarnessConfig {
                steps: 400,
                action_repeat: 1,
                eval_every: 200,
                eval_episodes: 2,
                checkpoint_every: 200,
                log_every: 32,
                ..Self::GUARDS
            },
        }
    }

    /// The documented range of every numeric `run.*` setting (checked by [`Self::validate`],
    /// printed by `bench config show`).
    pub const RANGES: &'static [Setting] = &[
        at_least("steps", 1.0).meaning("env steps per job"),
        at_least("action_repeat", 1.0),
        at_least("eval_every", 1.0),
        at_least("eval_episodes", 1.0).meaning("at most the scenario's evaluation seeds"),
        at_least("checkpoint_every", 1.0),
        at_least("log_every", 1.0),
        at_least("inject_nan_at_update", 1.0).meaning("counts updates from 1"),
    ];

    pub fn validate(&self) -> Result<()> {
        let tree = agents::overrides::to_tree(self)?;
        agents::ranges::check(&tree, &[("", Self::RANGES)], "run.")?;
        if self.inject_nan_into.is_some() && self.inject_nan_at_update.is_none() {
            bail!("`run.inject_nan_into` needs `run.inject_nan_at_update`");
        }
        Ok(())
    }

    /// Applies `run.KEY=VALUE` overrides (keys with their `run.` prefix), through the same
    /// parser as the agents' `--set`: unknown keys, wrong types and non-finite numbers are
    /// refused with the key named.
    pub fn with_overrides(&self, sets: &[String]) -> Result<HarnessConfig> {
        #[derive(Serialize, Deserialize)]
        struct Section {
            run: HarnessConfig,
        }
        // The test hooks are unset `Option`s, absent from the TOML tree; the schema has them.
        let schema = agents::overrides::to_tree(&Section {
            run: HarnessConfig {
                inject_nan_at_update: Some(1),
                inject_nan_into: Some(String::new()),
                ..self.clone()
            },
        })?;
        let out: Section = agents::overrides::apply(&Section { run: self.clone() }, &schema, sets)?;
        Ok(out.run)
    }
}

/// One scenario as the run saw it: its text is kept so that a job never depends on files
/// that may change after the run started.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ScenarioEntry {
    pub source: String,
    pub id: String,
    pub sha256: String,
    pub text: String,
}

/// The same scenario whatever path it was found at: `source` is where the text came from, not
/// what it is, so a run resumes from another directory or checkout.
impl PartialEq for ScenarioEntry {
    fn eq(&self, other: &Self) -> bool {
        (&self.id, &self.sha256, &self.text) == (&other.id, &other.sha256, &other.text)
    }
}

/// One (scenario, algorithm or variant, seed): the unit of work of a worker process.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Job {
    /// Output folder relative to the run directory: `LABEL/seed-K`, or
    /// `SCENARIO/LABEL/seed-K` when the run has several scenarios (see [`Job::label`]).
    pub dir: String,
    /// The code that trains it.
    pub algo: Algo,
    /// The `--variant` this job belongs to; absent for an `--algo` job, and in every run.toml
    /// written before variants existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variant: Option<String>,
    pub seed: u64,
    /// Key into [`Plan::scenarios`].
    pub scenario: String,
}

impl Job {
    /// What the job is shown and grouped as, and its key into [`Plan::agents`]: the variant's
    /// name, or the algorithm's.
    pub fn label(&self) -> String {
        self.variant
            .clone()
            .unwrap_or_else(|| self.algo.to_string())
    }
}

/// Everything that determines the results; compared on `--resume`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    pub preset: Preset,
    pub harness: HarnessConfig,
    /// libtorch intra-op threads of every job (fixed, so results do not depend on `--jobs`).
    pub threads_per_job: i32,
    /// Resolved agent configs by label (an algorithm's name, or a variant's); each job sets
    /// `seed` to its own.
    pub agents: BTreeMap<String, AgentConfig>,
    pub scenarios: BTreeMap<String, ScenarioEntry>,
    /// The `--variant`s as given, in order (their resolved configs are in `agents`); absent
    /// in runs without variants.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub variants: Vec<variant::Variant>,
    pub jobs: Vec<Job>,
}

/// Facts about the software, for the record (not compared on resume).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Provenance {
    pub command: Vec<String>,
    pub git_revision: String,
    pub bench_version: String,
    pub tch_version: String,
    pub libtorch_version: String,
    pub cores: usize,
}

/// The file `run.toml`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunFile {
    pub provenance: Provenance,
    /// The machine that started the run (each job's own is in `JOB/machine.toml`); absent in
    /// runs made before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub machine: Option<crate::machine::Machine>,
    /// SHA-256 of `plan` as written ([`Plan::digest`]): the commands that go on from
    /// the file refuse a plan edited since (`recorded::check`). Absent in runs made before it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plan_sha256: Option<String>,
    pub plan: Plan,
}

pub const RUN_FILE: &str = "run.toml";

impl RunFile {
    pub fn read(run_dir: &Path) -> Result<RunFile> {
        let path = run_dir.join(RUN_FILE);
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        toml::from_str(&text).with_context(|| format!("parsing {}", path.display()))
    }

    /// Writes the file with the digest of its plan.
    pub fn write(&self, run_dir: &Path) -> Result<()> {
        let sealed = RunFile {
            plan_sha256: Some(self.plan.digest()?),
            ..self.clone()
        };
        let text = toml::to_string(&sealed).context("serialising run.toml")?;
        crate::io::write_text_atomically(&run_dir.join(RUN_FILE), &text)
    }
}

impl Plan {
    /// SHA-256 of the plan's TOML tree, keys sorted: the same for the plan `bench run` writes
    /// and for the tree read back from the file ([`tree_digest`]), whatever fields later
    /// versions add with defaults.
    pub fn digest(&self) -> Result<String> {
        let tree = toml::Value::try_from(self).context("serialising the plan")?;
        Ok(tree_digest(&tree))
    }

    /// Job `index`, as a worker or `bench run-job` asks for it.
    pub fn job(&self, index: usize) -> Result<&Job> {
        self.jobs
            .get(index)
            .with_context(|| format!("run.toml has {} jobs, no job {index}", self.jobs.len()))
    }

    /// The libtorch device of the jobs, as `machine.toml` records it (`cpu`, `cuda:0`).
    pub fn torch_device(&self) -> String {
        let cuda = self
            .agents
            .values()
            .any(|c| c.device == agents::device::DeviceChoice::Cuda);
        if cuda { "cuda:0" } else { "cpu" }.to_string()
    }

    /// The agent config of `job`: its label's config (its algorithm's or its variant's) with
    /// the job's seed.
    pub fn agent_config(&self, job: &Job) -> Result<AgentConfig> {
        let label = job.label();
        let mut cfg = self
            .agents
            .get(&label)
            .with_context(|| format!("run.toml has no agent config for {label}"))?
            .clone();
        if cfg.algo() != job.algo {
            // A hand-edited run.toml: the job would train other code than its record says.
            bail!(
                "run.toml: job {} is a {} job, but [plan.agents.{label}] is {}'s config",
                job.dir,
                job.algo,
                cfg.algo()
            );
        }
        cfg.seed = job.seed;
        Ok(cfg)
    }

    pub fn scenario(&self, job: &Job) -> Result<sim::Scenario> {
        let entry = self
            .scenarios
            .get(&job.scenario)
            .with_context(|| format!("run.toml has no scenario `{}`", job.scenario))?;
        sim::Scenario::from_toml(&entry.text, &entry.source)
            .with_context(|| format!("scenario `{}` stored in run.toml", job.scenario))
    }
}

/// SHA-256 of `bytes`, in hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The digest of a TOML tree with its keys sorted (a table's order is the writer's).
pub fn tree_digest(tree: &toml::Value) -> String {
    fn sorted(v: &toml::Value) -> toml::Value {
        match v {
            toml::Value::Table(t) => {
                let mut keys: Vec<&String> = t.keys().collect();
                keys.sort();
                toml::Value::Table(
                    keys.into_iter()
                        .map(|k| (k.clone(), sorted(&t[k])))
                        .collect(),
                )
            }
            toml::Value::Array(a) => toml::Value::Array(a.iter().map(sorted).collect()),
            other => other.clone(),
        }
    }
    let text = toml::to_string(&sorted(tree)).unwrap_or_else(|_| format!("{tree:?}"));
    sha256_hex(text.as_bytes())
}

/// The stream index of training episode `k` of job seed `s`: `s·2³² + k`, distinct across
/// jobs and episodes; [`scenario_train_seed`] maps it into the scenario's training seeds.
pub fn train_episode_seed(job_seed: u64, episode: u64) -> u64 {
    (job_seed << 32) | (episode & 0xffff_ffff)
}

/// The env seed of a training episode on `scenario`: the stream index above, mapped into the
/// scenario's `[seeds] train_seeds` range, which its validation keeps apart from `eval_seeds`.
pub fn scenario_train_seed(scenario: &sim::Scenario, job_seed: u64, episode: u64) -> u64 {
    scenario.train_seed(train_episode_seed(job_seed, episode))
}

/// The env seed of evaluation episode `i` on `scenario`: its `[seeds] eval_seeds`, in order.
/// No caller asks for more episodes than the range holds: each refuses them first
/// ([`eval_seeds_short`]).
pub fn scenario_eval_seed(scenario: &sim::Scenario, i: u64) -> u64 {
    let range = scenario.seeds.eval_seeds;
    range.first + i % range.count()
}

/// The evaluation seeds `scenario` holds, when they are fewer than `episodes`: episodes
/// beyond the range would repeat its seeds (the same episode counted twice, and a spread of
/// 0 from one seed), so `bench run` and `bench eval` refuse them, each in its own words.
pub fn eval_seeds_short(scenario: &sim::Scenario, episodes: u32) -> Option<u64> {
    let seeds = scenario.seeds.eval_seeds.count();
    (seeds < episodes as u64).then_some(seeds)
}

/// Jobs in a fixed order: algorithms as given, then variants as given; within each,
/// scenarios, then seeds.
pub fn jobs(
    algos: &[Algo],
    variants: &[variant::Variant],
    scenarios: &[String],
    seeds: u64,
) -> Vec<Job> {
    let entries = algos
        .iter()
        .map(|a| (*a, None))
        .chain(variants.iter().map(|v| (v.algo, Some(v.name.clone()))));
    let mut out = Vec::new();
    for (algo, variant) in entries {
        let label = variant.clone().unwrap_or_else(|| algo.to_string());
        for sc in scenarios {
            for seed in 0..seeds {
                let dir = if scenarios.len() > 1 {
                    format!("{sc}/{label}/seed-{seed}")
                } else {
                    format!("{label}/seed-{seed}")
                };
                out.push(Job {
                    dir,
                    algo,
                    variant: variant.clone(),
                    seed,
                    scenario: sc.clone(),
                });
            }
        }
    }
    out
}

/// Splits `--set` overrides into the harness's (`run.*`) and the agents' (everything else).
pub fn split_overrides(overrides: &[String]) -> (Vec<String>, Vec<String>) {
    overrides.iter().cloned().partition(|o| {
        o.split('=')
            .next()
            .is_some_and(|k| k.trim().starts_with("run."))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every numeric `run.*` setting has a range, the test hooks included.
    #[test]
    fn every_numeric_harness_setting_has_a_range() {
        let all = HarnessConfig {
            inject_nan_at_update: Some(1),
            inject_nan_into: Some("actor".into()),
            ..HarnessConfig::preset(Preset::Smoke)
        };
        let tree = agents::overrides::to_tree(&all).unwrap();
        let ranges = [("", HarnessConfig::RANGES)];
        assert!(agents::ranges::undeclared(&tree, &ranges).is_empty());
        assert!(agents::ranges::stale(&tree, &ranges).is_empty());
        let e = all
            .with_overrides(&["run.eval_every=0".into()])
            .unwrap()
            .validate()
            .unwrap_err();
        assert!(
            e.to_string()
                .contains("`run.eval_every` must be >= 1, got 0"),
            "{e}"
        );
    }

    #[test]
    fn training_episode_streams_differ_between_jobs() {
        for s in 0..5 {
            for k in [0, 1, 1000] {
                let t = train_episode_seed(s, k);
                assert!(t < 1 << 63);
                assert_ne!(t, train_episode_seed(s + 1, k));
            }
        }
    }

    #[test]
    fn variants_come_after_the_algorithms_in_folders_of_their_own() {
        let v = variant::parse("lvm-one-critic=lvm:lvm.n_critics=1").unwrap();
        let one = jobs(
            &[Algo::Dreamer],
            std::slice::from_ref(&v),
            &["ring".into()],
            2,
        );
        let dirs: Vec<(&str, String)> = one.iter().map(|j| (j.dir.as_str(), j.label())).collect();
        assert_eq!(
            dirs,
            [
                ("dreamer/seed-0", "dreamer".to_string()),
                ("dreamer/seed-1", "dreamer".into()),
                ("lvm-one-critic/seed-0", "lvm-one-critic".into()),
                ("lvm-one-critic/seed-1", "lvm-one-critic".into()),
            ]
        );
        assert_eq!(one[2].algo, Algo::Lvm);
        let two = jobs(&[], &[v], &["a".into(), "b".into()], 1);
        assert_eq!(two[1].dir, "b/lvm-one-critic/seed-0");
    }

    /// A job record as run.toml held it before variants existed (no `variant` key) still
    /// reads, and an `--algo` job is written without the key, so such files are unchanged.
    #[test]
    fn job_records_without_a_variant_read_and_are_written_as_before() {
        let old = "dir = \"lvm/seed-0\"\nalgo = \"lvm\"\nseed = 0\nscenario = \"ring\"\n";
        let job: Job = toml::from_str(old).unwrap();
        assert_eq!(
            (job.variant.as_deref(), job.label()),
            (None, "lvm".to_string())
        );
        assert_eq!(toml::to_string(&job).unwrap(), old);
        let labelled = Job {
            variant: Some("lvm-k1".into()),
            ..job
        };
        let text = toml::to_string(&labelled).unwrap();
        assert!(text.contains("variant = \"lvm-k1\""), "{text}");
        assert_eq!(toml::from_str::<Job>(&text).unwrap(), labelled);
    }

    /// The seeds of jobs' training episodes and of evaluation episodes on a scenario with
    /// short ranges, against values worked out by hand from `s·2³² + k` mapped into
    /// `[100, 109]` and from the evaluation range `[500, 503]`.
    #[test]
    fn scenario_seed_splits_are_honoured() {
        let mut sc = sim::Scenario::ring();
        sc.seeds.train_seeds = sim::scenario::SeedRange {
            first: 100,
            last: 109,
        };
        sc.seeds.eval_seeds = sim::scenario::SeedRange {
            first: 500,
            last: 503,
        };
        // 2³² ends in 6, so job s's first episode is seed 100 + (6·s mod 10).
        let first_episodes: Vec<u64> = (0..5).map(|s| scenario_train_seed(&sc, s, 0)).collect();
        assert_eq!(first_episodes, [100, 106, 102, 108, 104]);
        let job_0: Vec<u64> = [0, 1, 9, 10, 13]
            .map(|k| scenario_train_seed(&sc, 0, k))
            .into();
        assert_eq!(job_0, [100, 101, 109, 100, 103]);
        let evals: Vec<u64> = (0..4).map(|i| scenario_eval_seed(&sc, i)).collect();
        assert_eq!(evals, [500, 501, 502, 503]);
        assert_eq!(eval_seeds_short(&sc, 4), None);
        assert_eq!(eval_seeds_short(&sc, 5), Some(4));
    }
}
