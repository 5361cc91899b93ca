//! The first stage: a `bench run` command line resolved into its [`Plan`], every setting
//! through [`Settings`] and every scenario loaded once, its text kept in the plan.

use super::args::{RunArgs, MAX_SEEDS};
use super::settings::{check_adapter_flag, Settings};
use super::variant::{self, Variant};
use super::{eval_seeds_short, HarnessConfig, ObsMode, Plan, ScenarioEntry};
use agents::config::{AgentConfig, Algo, Preset};
use anyhow::{bail, Context, Result};
use std::collections::BTreeMap;
use std::path::Path;

fn parse_algos(names: &[String]) -> Result<Vec<Algo>> {
    let mut algos = Vec::new();
    for n in names {
        let a: Algo = n
            .trim()
            .parse()
            .map_err(|e| anyhow::anyhow!("--algo: unknown algorithm: {e}"))?;
        if algos.contains(&a) {
            bail!("--algo: `{a}` is listed twice");
        }
        algos.push(a);
    }
    Ok(algos)
}

/// An algorithm that learns from pixels alone (its `Algorithm::needs_images`) is refused with
/// `run.obs=state`, as an algorithm or a variant.
fn check_observations(harness: &HarnessConfig, algos: &[Algo], variants: &[Variant]) -> Result<()> {
    if harness.obs != ObsMode::State {
        return Ok(());
    }
    let why = |algo: Algo| {
        agents::config::AlgoConfig::paper(algo)
            .sections()
            .needs_images()
    };
    if let Some((algo, why)) = algos.iter().find_map(|&a| why(a).map(|w| (a, w))) {
        bail!(
            "--set run.obs=state: {algo} learns from camera images ({why}); run it with \
             run.obs=image, the default, or leave it out of --algo"
        );
    }
    if let Some((v, why)) = variants.iter().find_map(|v| why(v.algo).map(|w| (v, w))) {
        bail!(
            "--set run.obs=state: variant `{}` is {}'s, which learns from camera images \
             ({why}); run it with run.obs=image, the default, or leave it out",
            v.name,
            v.algo
        );
    }
    Ok(())
}

/// A name for a scenario within the run: its registered name, or a file's stem.
fn scenario_key(arg: &str) -> String {
    Path::new(arg)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| arg.to_string())
}

/// The `--scenario`s by key, and their keys in the order given.
fn load_scenarios(
    names: &[String],
    harness: &HarnessConfig,
) -> Result<(BTreeMap<String, ScenarioEntry>, Vec<String>)> {
    let mut scenarios: BTreeMap<String, ScenarioEntry> = BTreeMap::new();
    let mut keys = Vec::new();
    for name in names {
        let loaded = sim::scenario::load(name).with_context(|| format!("--scenario {name}"))?;
        let key = scenario_key(name);
        if scenarios.contains_key(&key) {
            bail!("--scenario: `{key}` is listed twice");
        }
        // One job per scenario, not one per name it goes by (`ring,ring-v1`): refused rather
        // than merged, since which name would label the jobs' folders is the user's choice.
        let digest = loaded.digest();
        if let Some((other, _)) = scenarios.iter().find(|(_, e)| e.sha256 == digest) {
            bail!(
                "--scenario: `{name}` is the same scenario as `{other}` ({}, the same file \
                 text); give it once",
                loaded.scenario.id
            );
        }
        if let Some(eval_seeds) = eval_seeds_short(&loaded.scenario, harness.eval_episodes) {
            bail!(
                "--scenario {name}: `[seeds] eval_seeds` of {} holds {eval_seeds} seed(s), fewer \
                 than the {} evaluation episodes (`run.eval_episodes`); widen the range or \
                 lower `--set run.eval_episodes`",
                loaded.source,
                harness.eval_episodes
            );
        }
        keys.push(key.clone());
        scenarios.insert(
            key,
            ScenarioEntry {
                source: loaded.source.clone(),
                id: loaded.scenario.id.clone(),
                sha256: digest,
                text: loaded.text.clone(),
            },
        );
    }
    Ok((scenarios, keys))
}

/// Threads per job are fixed by the config, never by --jobs, so that --jobs cannot change
/// the numbers (libtorch's reductions depend on the thread count). A preset with
/// `threads = 0` (paper) gets the cores shared among the jobs that can run at once.
/// Both are said: `threads = 0` resolves to a number that depends on this machine and the
/// job count (so, through libtorch's reductions, do the results), and a count above the
/// cores is kept (the numbers then match a run of that many threads elsewhere, such as the
/// Slurm nodes of `--emit slurm`) but time-slices each job's threads.
fn threads_per_job(agents_cfg: &BTreeMap<String, AgentConfig>, jobs: usize) -> i32 {
    let preset_threads = agents_cfg.values().map(|c| c.threads).max().unwrap_or(0);
    let cores = crate::machine::cores();
    if preset_threads > 0 {
        if preset_threads as usize > cores {
            log::warn!(
                "threads = {preset_threads} per job on this machine's {cores} core(s): kept, \
                 so that results match {preset_threads}-thread runs elsewhere, but each job's \
                 threads share {cores} core(s) (slower than --set threads={cores} or fewer)"
            );
        }
        preset_threads
    } else {
        let n = (cores / jobs.clamp(1, cores)).max(1);
        log::info!(
            "threads = 0: {n} libtorch thread(s) per job, this machine's {cores} core(s) \
             divided among the {} job(s) that run at once; the results depend on the thread \
             count, so set --set threads={n} to repeat them elsewhere",
            jobs.clamp(1, cores)
        );
        n as i32
    }
}

/// The plan of a `bench run` command line.
pub fn resolve_plan(args: &RunArgs) -> Result<Plan> {
    check_adapter_flag(&args.overrides, args.render_adapter)?;
    let algos = parse_algos(&args.algo)?;
    let variants = variant::parse_all(&args.variants)?;
    if args.seeds == 0 || args.seeds > MAX_SEEDS {
        // Above 2³¹ training episode seeds would collide with each other and with the
        // evaluation seeds (see `plan::train_episode_seed`); far below that the job list
        // itself would not fit in memory.
        bail!(
            "--seeds must be between 1 and {MAX_SEEDS}, got {}",
            args.seeds
        );
    }
    let preset: Preset = args
        .preset
        .parse()
        .map_err(|e| anyhow::anyhow!("--preset: {e}"))?;
    let settings = Settings {
        preset,
        overrides: &args.overrides,
        steps: args.steps,
        render_adapter: args.render_adapter,
        device: args.device.as_deref(),
    };
    let harness = settings.harness().context("--set")?;
    harness.validate().context("--set")?;
    check_observations(&harness, &algos, &variants)?;
    let (scenarios, keys) = load_scenarios(&args.scenario, &harness)?;
    let jobs = super::jobs(&algos, &variants, &keys, args.seeds);
    let mut agents_cfg: BTreeMap<String, AgentConfig> =
        settings.agents(&algos, &variants)?.into_iter().collect();
    let threads_per_job = threads_per_job(&agents_cfg, jobs.len());
    for cfg in agents_cfg.values_mut() {
        cfg.threads = threads_per_job;
    }
    let plan = Plan {
        preset,
        harness,
        threads_per_job,
        agents: agents_cfg,
        scenarios,
        variants,
        jobs,
    };
    for line in super::precision::summary(&plan) {
        log::info!("{line}");
    }
    Ok(plan)
}
