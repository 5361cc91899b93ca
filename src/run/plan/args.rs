//! The command line of `bench run`: what the first stage turns into a [`super::Plan`]
//! (`resolve`), with the flags that say how to launch it (`--jobs`, `--resume`, `--emit`, ...).

use sim::render::AdapterChoice;
use std::path::PathBuf;

/// The most seeds one run may have.
pub const MAX_SEEDS: u64 = 10_000;

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Emit {
    /// An sbatch job array.
    Slurm,
}

#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// Algorithms, comma-separated: lvm, dreamer, dreamerv3, slac. May be left out when `--variant`s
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
    pub emit: Option<Emit>,
    /// With `--emit slurm`: an `#SBATCH` option as KEY=VALUE (`partition=gpu`,
    /// `account=lab`, `gres=gpu:1`, `time=02:00:00`, `mem=8G`) or a bare KEY; replaces the
    /// default of the same name. Repeatable.
    #[arg(long = "slurm-opt", value_name = "KEY=VALUE")]
    pub slurm_opts: Vec<String>,
    /// `--render-adapter` (or BENCH_RENDER_ADAPTER), a flag of every command: set by
    /// `execute`, applied as `run.render_adapter` (see [`super::settings::Settings`]).
    #[arg(skip)]
    pub render_adapter: Option<AdapterChoice>,
}
