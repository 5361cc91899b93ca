//! `bench run`: resolves the plan (algorithms × scenarios × seeds), writes `run.toml`, and
//! runs every job in a worker process (`bench worker`, hidden), `--jobs` at a time.

pub mod actions;
pub mod csv_log;
mod dry_run;
pub mod episode;
pub mod estimate;
pub mod eval;
pub mod fault;
pub mod job;
pub mod lock;
pub mod plan;
mod pool;
pub mod progress;
pub mod recon;
pub mod resume;
pub mod state;
pub mod stop;
pub mod variant;

use crate::logging::LogLevel;
use crate::machine::Machine;
use agents::config::{AgentConfig, Algo, Preset};
use anyhow::{bail, Context, Result};
use plan::{HarnessConfig, Plan, Provenance, RunFile, ScenarioEntry};
use sim::render::AdapterChoice;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Algorithms, comma-separated: lvm, dreamer, slac. May be left out when `--variant`s
    /// are given: a run of variants alone, reported beside another run's algorithms with
    /// `bench report DIR --with OTHER`.
    #[arg(long, value_delimiter = ',', required_unless_present = "variants")]
    pub algo: Vec<String>,
    /// Seeds per algorithm and scenario: 0..N.
    #[arg(long, default_value_t = 5)]
    pub seeds: u64,
    /// Scenarios, comma-separated: registered names, versioned ids or TOML paths.
    #[arg(long, value_delimiter = ',', default_value = sim::scenario::DEFAULT_SCENARIO)]
    pub scenario: Vec<String>,
    /// Env steps per job (same as `--set run.steps=N`).
    #[arg(long)]
    pub steps: Option<u64>,
    /// paper, cpu or smoke: agents' sizes and the harness schedule.
    #[arg(long, default_value = "cpu")]
    pub preset: String,
    /// Dotted overrides: agent keys (`model.deter=64`, see `bench config show`) or harness
    /// keys (`run.eval_every=1000`, `run.eval_episodes`, `run.checkpoint_every`,
    /// `run.log_every`, `run.action_repeat`, `run.steps`). Repeatable.
    #[arg(long = "set")]
    pub overrides: Vec<String>,
    /// A labelled variant of an algorithm in the same run (an ablation):
    /// `NAME=ALGO:KEY=VALUE[,KEY=VALUE...]`, e.g. `lvm-one-critic=lvm:lvm.n_critics=1`. Its
    /// config is ALGO's preset, the `--set` overrides that apply to ALGO, then its own; its
    /// jobs (after the `--algo` ones) write into `NAME/seed-K`, and `bench report` gives it a
    /// row of its own. ALGO need not be in `--algo`. Repeatable.
    #[arg(long = "variant", value_name = "NAME=ALGO:KEY=VALUE,...")]
    pub variants: Vec<String>,
    /// Output directory (default `results/ALGOS-PRESET`); must not exist unless `--resume`.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker processes at once (default: as many as fit the cores at the jobs' thread count).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Continue the unfinished jobs of an existing output directory from their checkpoints.
    #[arg(long)]
    pub resume: bool,
    /// With --resume: rerun these jobs (`ALGO/seed-K` or `VARIANT/seed-K`, as --dry-run lists
    /// them) from scratch, deleting what they wrote. Comma-separated or repeated.
    #[arg(long, value_delimiter = ',', requires = "resume")]
    pub restart: Vec<String>,
    /// List the jobs with time estimates (from a short calibration here) and exit without
    /// writing anything.
    #[arg(long)]
    pub dry_run: bool,
    /// Without a terminal, log a progress line (jobs done, ETA) every this many seconds.
    #[arg(long, default_value_t = 300, value_parser = clap::value_parser!(u64).range(1..))]
    pub progress_every: u64,
    /// cpu or cuda (same as `--set device=...`).
    #[arg(long)]
    pub device: Option<String>,
    /// `slurm`: write the run directory plus `slurm/` (an sbatch array script, one task per
    /// job, at most `--jobs` at once) and train nothing; see `docs/cluster.md`.
    #[arg(long, value_enum)]
    pub emit: Option<crate::slurm::Emit>,
    /// With `--emit slurm`: an `#SBATCH` option as KEY=VALUE (`partition=gpu`,
    /// `account=lab`, `gres=gpu:1`, `time=02:00:00`, `mem=8G`) or a bare KEY; replaces the
    /// default of the same name. Repeatable.
    #[arg(long = "slurm-opt", value_name = "KEY=VALUE")]
    pub slurm_opts: Vec<String>,
}

#[derive(clap::Args, Debug)]
pub struct WorkerArgs {
    #[arg(long)]
    pub run: PathBuf,
    #[arg(long)]
    pub job: usize,
}

/// The most seeds one run may have.
pub const MAX_SEEDS: u64 = 10_000;

pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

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

/// SLAC learns from pixels alone: refused with `run.obs=state`, as an algorithm or a variant.
fn check_observations(
    harness: &HarnessConfig,
    algos: &[Algo],
    variants: &[variant::Variant],
) -> Result<()> {
    if harness.obs != plan::ObsMode::State {
        return Ok(());
    }
    if algos.contains(&Algo::Slac) {
        bail!(
            "--set run.obs=state: SLAC learns from camera images (its latent model encodes and \
             decodes pixels); run it with run.obs=image, the default, or leave it out of --algo"
        );
    }
    if let Some(v) = variants.iter().find(|v| v.algo == Algo::Slac) {
        bail!(
            "--set run.obs=state: variant `{}` is SLAC's, which learns from camera images; \
             run it with run.obs=image, the default, or leave it out",
            v.name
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

pub fn resolve_plan(args: &RunArgs) -> Result<Plan> {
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
    let (harness_sets, agent_sets) = plan::split_overrides(&args.overrides);
    let mut harness = HarnessConfig::preset(preset)
        .with_overrides(&harness_sets)
        .context("--set")?;
    if let Some(steps) = args.steps {
        harness.steps = steps;
    }
    harness.validate().context("--set")?;
    check_observations(&harness, &algos, &variants)?;

    let mut scenarios: BTreeMap<String, ScenarioEntry> = BTreeMap::new();
    let mut keys = Vec::new();
    for name in &args.scenario {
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
        let eval_seeds = loaded.scenario.seeds.eval_seeds.count();
        if eval_seeds < harness.eval_episodes as u64 {
            // Episodes beyond the range would repeat its seeds: the same episode counted
            // twice, and a spread of 0 from one seed.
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
    let jobs = plan::jobs(&algos, &variants, &keys, args.seeds);

    let mut agents_cfg: BTreeMap<String, AgentConfig> = crate::config_cmd::resolve_labelled(
        &algos,
        &variants,
        preset,
        args.device.as_deref(),
        &agent_sets,
    )?
    .into_iter()
    .collect();
    // Threads per job are fixed by the config, never by --jobs, so that --jobs cannot change
    // the numbers (libtorch's reductions depend on the thread count). A preset with
    // `threads = 0` (paper) gets the cores shared among the jobs that can run at once.
    let preset_threads = agents_cfg.values().map(|c| c.threads).max().unwrap_or(0);
    let threads_per_job = if preset_threads > 0 {
        preset_threads
    } else {
        (cores() / jobs.len().clamp(1, cores())).max(1) as i32
    };
    for cfg in agents_cfg.values_mut() {
        cfg.threads = threads_per_job;
    }
    Ok(Plan {
        preset,
        harness,
        threads_per_job,
        agents: agents_cfg,
        scenarios,
        variants,
        jobs,
    })
}

fn provenance() -> Provenance {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let mut rev = git(&["rev-parse", "HEAD"]).unwrap_or_else(|| "unknown".into());
    if git(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty()) {
        rev.push_str("-dirty");
    }
    let libtorch = option_env!("LIBTORCH")
        .and_then(|dir| std::fs::read_to_string(Path::new(dir).join("version.py")).ok())
        .and_then(|text| {
            text.lines()
                .find_map(|l| l.strip_prefix("__version__ = "))
                .map(|v| v.trim_matches(|c| c == '\'' || c == '"').to_string())
        })
        .unwrap_or_else(|| "unknown".into());
    Provenance {
        command: std::env::args().collect(),
        git_revision: rev,
        bench_version: env!("CARGO_PKG_VERSION").into(),
        tch_version: "0.26.0".into(),
        libtorch_version: libtorch,
        cores: cores(),
    }
}

fn default_out(args: &RunArgs) -> PathBuf {
    let mut names: Vec<String> = args.algo.iter().map(|a| a.trim().to_string()).collect();
    if names.is_empty() {
        // A run of variants alone is named after them.
        names = args
            .variants
            .iter()
            .map(|v| v.split('=').next().unwrap_or_default().trim().to_string())
            .collect();
    }
    PathBuf::from("results").join(format!("{}-{}", names.join("-"), args.preset))
}

/// `--render-adapter` (or BENCH_RENDER_ADAPTER) as the run's `run.render_adapter`.
fn apply_adapter_flag(args: &mut RunArgs, adapter: Option<AdapterChoice>) -> Result<()> {
    let Some(adapter) = adapter else {
        return Ok(());
    };
    let (harness_sets, _) = plan::split_overrides(&args.overrides);
    let given = harness_sets
        .iter()
        .filter_map(|o| o.split_once('='))
        .find(|(k, _)| k.trim() == "run.render_adapter");
    if let Some((_, v)) = given {
        let v = v.trim().trim_matches('"');
        if v.parse::<AdapterChoice>().ok() != Some(adapter) {
            bail!("--render-adapter {adapter} contradicts --set run.render_adapter={v}");
        }
    }
    args.overrides.push(format!("run.render_adapter={adapter}"));
    Ok(())
}

/// What can be checked before the output directory is made: the device the networks run on
/// and the adapter that draws the camera. Returns the machine, for run.toml.
fn preflight(plan: &Plan) -> Result<Machine> {
    if let Some(cfg) = plan.agents.values().next() {
        cfg.device
            .resolve()
            .map_err(|e| anyhow::anyhow!("--device {}: {e}", plan.torch_device()))?;
    }
    sim::render::set_adapter_choice(plan.harness.render_adapter)?;
    let machine = Machine::probe(plan.threads_per_job, &plan.torch_device(), true);
    if let Some(e) = &machine.render_error {
        bail!("the camera cannot be drawn: {e}");
    }
    Ok(machine)
}

pub fn run(mut args: RunArgs, adapter: Option<AdapterChoice>, log_level: LogLevel) -> Result<()> {
    apply_adapter_flag(&mut args, adapter)?;
    let plan = resolve_plan(&args)?;
    let out = args.out.clone().unwrap_or_else(|| default_out(&args));
    let fit = (cores() / plan.threads_per_job.max(1) as usize).max(1);
    let workers = args.jobs.unwrap_or(fit).clamp(1, plan.jobs.len());
    if args.jobs == Some(0) {
        bail!("--jobs must be >= 1");
    }
    if !args.slurm_opts.is_empty() && args.emit.is_none() {
        bail!("--slurm-opt only applies with --emit slurm");
    }
    if args.dry_run {
        return dry_run::print(&plan, &out, workers);
    }
    if let Some(emit) = args.emit {
        return crate::slurm::emit(emit, &args, &plan, &out);
    }
    if workers * plan.threads_per_job as usize > cores() {
        log::warn!(
            "{workers} jobs × {} threads exceed the {} cores: expect contention",
            plan.threads_per_job,
            cores()
        );
    }
    let machine = preflight(&plan)?;
    let (pending, refused) = if args.resume {
        prepare_resume(&out, &plan, &args.restart)?
    } else {
        if out.exists() && replaceable(&out) {
            // A run none of whose jobs wrote a checkpoint (it failed at start): a resume
            // would restart every job anyway, so the corrected command takes its place.
            log::warn!(
                "{}: no job of the run there wrote a checkpoint; replacing it with this run",
                out.display()
            );
            std::fs::remove_dir_all(&out).with_context(|| format!("removing {}", out.display()))?;
        }
        if out.exists() {
            bail!(
                "output directory {} already exists: pass --resume to continue it, or choose \
                 another --out (it is never overwritten)",
                out.display()
            );
        }
        create_run_dir(&out, &plan, Some(machine))?;
        ((0..plan.jobs.len()).collect(), Vec::new())
    };
    for why in &refused {
        log::error!("not resumed: {why}");
    }
    log::info!(
        "{} of {} jobs to run into {}, {workers} at a time",
        pending.len(),
        plan.jobs.len(),
        out.display()
    );
    let settings = pool::PoolSettings {
        workers,
        log_level,
        progress_every: std::time::Duration::from_secs(args.progress_every),
    };
    let result = pool::run_all(&out, &plan, &pending, &settings);
    if let Err(e) = result {
        if resume::no_progress(&out, &plan) {
            bail!(
                "{e:#}\nNo job got as far as its first checkpoint, so nothing in {} would be \
                 kept: fix the cause and run the corrected command again (without --resume: it \
                 replaces the folder), or this one with --resume.",
                out.display()
            );
        }
        return Err(with_refused(e, &refused));
    }
    if !refused.is_empty() {
        bail!(
            "{} of {} jobs were not resumed (the others ran):\n  {}",
            refused.len(),
            plan.jobs.len(),
            refused.join("\n  ")
        );
    }
    Ok(())
}

/// Makes the new run directory `out` with its `run.toml` (`bench run` and `--emit slurm`).
pub(crate) fn create_run_dir(out: &Path, plan: &Plan, machine: Option<Machine>) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let written = RunFile {
        provenance: provenance(),
        machine,
        plan: plan.clone(),
    }
    .write(out);
    if let Err(e) = written {
        // The folder is ours and holds nothing yet: leave no half-made run behind (a
        // full or read-only disk fails here, before any job starts).
        let _ = std::fs::remove_dir_all(out);
        return Err(e.context(format!("starting the run in {}", out.display())));
    }
    Ok(())
}

fn with_refused(e: anyhow::Error, refused: &[String]) -> anyhow::Error {
    if refused.is_empty() {
        return e;
    }
    anyhow::anyhow!(
        "{e:#}\nand {} job(s) were not resumed:\n  {}",
        refused.len(),
        refused.join("\n  ")
    )
}

/// Whether `out` holds a run (its run.toml readable) of which no job wrote a checkpoint.
fn replaceable(out: &Path) -> bool {
    RunFile::read(out).is_ok_and(|saved| resume::no_progress(out, &saved.plan))
}

/// For an existing output folder whose jobs never reached a checkpoint: how to start over.
fn start_over_hint(out: &Path) -> String {
    if replaceable(out) {
        ". No job in it has written a checkpoint, so it holds nothing a resume would keep: \
         run the corrected command without --resume, which replaces it"
            .to_string()
    } else {
        String::new()
    }
}

/// The jobs of `out` still to run, after checking that `plan` is the one in its run.toml
/// and restarting the `restart` jobs; and the jobs refused, each with its reason and fix.
fn prepare_resume(
    out: &Path,
    plan: &Plan,
    restart: &[String],
) -> Result<(Vec<usize>, Vec<String>)> {
    if !out.join(plan::RUN_FILE).is_file() {
        bail!(
            "--resume: {} has no {}: nothing to resume",
            out.display(),
            plan::RUN_FILE
        );
    }
    let saved = RunFile::read(out)?;
    if saved.plan != *plan {
        let what = [
            ("preset", saved.plan.preset != plan.preset),
            (
                "harness schedule (run.*)",
                saved.plan.harness != plan.harness,
            ),
            (
                "thread count",
                saved.plan.threads_per_job != plan.threads_per_job,
            ),
            ("agent configs", saved.plan.agents != plan.agents),
            ("scenarios", saved.plan.scenarios != plan.scenarios),
            ("variants (--variant)", saved.plan.variants != plan.variants),
            ("jobs", saved.plan.jobs != plan.jobs),
        ]
        .iter()
        .filter(|(_, differs)| *differs)
        .map(|(w, _)| *w)
        .collect::<Vec<_>>()
        .join(", ");
        bail!(
            "--resume: this command's plan differs from {}/run.toml in: {what}; repeat the \
             original command with --resume{}",
            out.display(),
            start_over_hint(out)
        );
    }
    resume::restart(out, plan, restart)?;
    let mut pending = Vec::new();
    let mut refused = Vec::new();
    for (i, job) in plan.jobs.iter().enumerate() {
        match resume::standing(out, job) {
            resume::Standing::Finished => {}
            resume::Standing::Pending => {
                // Refused here, before any worker starts, for one clear message; the lock
                // each worker takes (`lock::acquire`) is what guarantees it.
                if let Some(who) = lock::holder(&out.join(&job.dir))? {
                    bail!(
                        "--resume: {} is already running ({who}); one process per job at a time",
                        job.dir
                    );
                }
                pending.push(i)
            }
            resume::Standing::Refused(why) => refused.push(why),
        }
    }
    Ok((pending, refused))
}

/// `bench worker`: one job, in its own process.
pub fn worker(args: WorkerArgs) -> Result<()> {
    pool::exit_when_parent_dies();
    let file = RunFile::read(&args.run)?;
    job::run(&args.run, &file.plan, args.job)
}
