//! `bench sim`: drive a scenario with a scripted policy, print a summary, optionally write a
//! filmstrip of camera frames; and `bench doctor`.

use anyhow::{Context, Result};
use sha2::{Digest, Sha256};
use sim::env::{Env, Obs};
use sim::policy::{LaneFollow, Policy, RandomPolicy};
use sim::render::IMAGE_SIZE;
use sim::{scenario, DrivingEnv};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum PolicyKind {
    Random,
    LaneFollow,
}

#[derive(clap::Args, Debug)]
pub struct SimArgs {
    /// Registered scenario name (`bench scenarios list`), versioned id, or a path to a TOML file.
    #[arg(long, default_value = scenario::DEFAULT_SCENARIO)]
    pub scenario: String,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Run this many env steps (episodes restart with seed + k).
    #[arg(long, conflicts_with = "episodes")]
    pub steps: Option<u64>,
    /// Run this many whole episodes (default 1).
    #[arg(long)]
    pub episodes: Option<u64>,
    #[arg(long, value_enum, default_value_t = PolicyKind::LaneFollow)]
    pub policy: PolicyKind,
    /// Write a filmstrip PNG of camera frames across the first episode.
    #[arg(long)]
    pub frames: Option<PathBuf>,
    /// Number of frames in the filmstrip.
    #[arg(long, default_value_t = 16)]
    pub frame_count: usize,
    /// Print one final JSON line instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// A hash of every observation byte and reward, for determinism checks.
struct Digest256(Sha256);

impl Digest256 {
    fn add(&mut self, obs: &Obs, reward: f64) {
        self.0.update(&obs.image);
        self.0.update(reward.to_le_bytes());
    }
    fn hex(self) -> String {
        self.0
            .finalize()
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }
}

/// Zero steps, episodes or frames would run or draw nothing while looking like a result.
fn check_sizes(args: &SimArgs) -> Result<()> {
    for (flag, value) in [
        ("--steps", args.steps),
        ("--episodes", args.episodes),
        ("--frame-count", Some(args.frame_count as u64)),
    ] {
        if value == Some(0) {
            anyhow::bail!("{flag} 0: must be at least 1");
        }
    }
    Ok(())
}

pub fn run(args: SimArgs) -> Result<()> {
    check_sizes(&args)?;
    let loaded = scenario::load(&args.scenario)?;
    let mut env = DrivingEnv::from_loaded(&loaded).context("creating the environment")?;
    let spec = env.spec();
    let mut policy: Box<dyn Policy> = match args.policy {
        PolicyKind::Random => Box::new(RandomPolicy::new(&spec, args.seed)),
        PolicyKind::LaneFollow => Box::new(LaneFollow::new(&loaded.scenario)),
    };
    let max_steps = loaded.scenario.task.max_steps as u64;
    let (step_budget, episode_budget) = match (args.steps, args.episodes) {
        (Some(s), _) => (s, u64::MAX),
        (None, e) => (u64::MAX, e.unwrap_or(1)),
    };
    let mut digest = Digest256(Sha256::new());
    let mut film: Vec<Vec<u8>> = Vec::new();
    // Spread the filmstrip over the part of the first episode that will actually run.
    let filmed_steps = max_steps.min(step_budget);
    let film_every = (filmed_steps / args.frame_count as u64).max(1);

    let started = Instant::now();
    let (mut steps, mut episodes, mut returns, mut lengths) = (0u64, 0u64, Vec::new(), Vec::new());
    let (mut abs_lat_sum, mut ended_early) = (0.0, 0u64);
    'episodes: while episodes < episode_budget && steps < step_budget {
        let (obs, mut info) = env.reset(args.seed + episodes)?;
        digest.add(&obs, 0.0);
        if episodes == 0 {
            film.push(obs.image.clone());
        }
        let (mut ret, mut len) = (0.0, 0u64);
        loop {
            let step = env.step(&policy.act(&info))?;
            steps += 1;
            len += 1;
            ret += step.reward;
            abs_lat_sum += step.info.lateral_error_m.abs();
            digest.add(&step.obs, step.reward);
            if episodes == 0 && len % film_every == 0 && film.len() < args.frame_count {
                film.push(step.obs.image.clone());
            }
            info = step.info;
            if step.terminated || step.truncated {
                ended_early += step.terminated as u64;
                episodes += 1;
                returns.push(ret);
                lengths.push(len);
                break;
            }
            if steps >= step_budget {
                break 'episodes;
            }
        }
    }
    let elapsed = started.elapsed().as_secs_f64();
    if let Some(path) = &args.frames {
        write_filmstrip(path, &film)?;
    }
    let mean = |v: &[f64]| {
        if v.is_empty() {
            f64::NAN
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    let summary = serde_json::json!({
        "scenario": loaded.scenario.id,
        "policy": format!("{:?}", args.policy).to_lowercase(),
        "seed": args.seed,
        "steps": steps,
        "episodes": episodes,
        "terminated_episodes": ended_early,
        "mean_return": mean(&returns),
        "mean_length": mean(&lengths.iter().map(|&l| l as f64).collect::<Vec<_>>()),
        // Over the steps run (at least one: `check_sizes`), finished episodes or not.
        "mean_abs_lateral_error_m": abs_lat_sum / steps as f64,
        "steps_per_s": steps as f64 / elapsed,
        "obs_digest": digest.hex(),
    });
    if args.json {
        println!("{summary}");
    } else {
        println!("scenario   {} ({})", loaded.scenario.id, loaded.source);
        println!("policy     {:?}, seed {}", args.policy, args.seed);
        println!("steps      {steps} in {episodes} finished episode(s), {ended_early} ended off-road or in a collision");
        if returns.is_empty() {
            println!("return     – (no episode finished within {steps} steps)");
        } else {
            println!("return     {:.2} mean per episode", mean(&returns));
        }
        println!(
            "|lateral|  {:.3} m mean",
            summary["mean_abs_lateral_error_m"]
                .as_f64()
                .unwrap_or(f64::NAN)
        );
        println!(
            "speed      {:.0} env-steps/s (camera on)",
            steps as f64 / elapsed
        );
        if let Some(path) = &args.frames {
            println!("frames     {} written to {}", film.len(), path.display());
        }
    }
    Ok(())
}

/// Lays frames side by side, 8 to a row, each scaled up 2× so a person can see them.
fn write_filmstrip(path: &Path, frames: &[Vec<u8>]) -> Result<()> {
    const SCALE: u32 = 2;
    const PER_ROW: usize = 8;
    const GAP: u32 = 2;
    let n = frames.len().max(1);
    let cols = n.min(PER_ROW) as u32;
    let rows = n.div_ceil(PER_ROW) as u32;
    let tile = IMAGE_SIZE * SCALE + GAP;
    let mut img =
        image::RgbImage::from_pixel(cols * tile - GAP, rows * tile - GAP, image::Rgb([255; 3]));
    for (k, f) in frames.iter().enumerate() {
        let (ox, oy) = ((k % PER_ROW) as u32 * tile, (k / PER_ROW) as u32 * tile);
        for y in 0..IMAGE_SIZE * SCALE {
            for x in 0..IMAGE_SIZE * SCALE {
                let i = (((y / SCALE) * IMAGE_SIZE + x / SCALE) * 3) as usize;
                img.put_pixel(ox + x, oy + y, image::Rgb([f[i], f[i + 1], f[i + 2]]));
            }
        }
    }
    crate::io::write_atomically(path, |tmp| {
        img.save_with_format(tmp, image::ImageFormat::Png)
            .map_err(anyhow::Error::from)
    })
    .with_context(|| format!("writing the filmstrip {}", path.display()))
}

/// `bench doctor`: opens the headless device and renders one frame.
pub fn doctor() -> Result<()> {
    let machine = crate::machine::Machine::probe(0, "cpu", false);
    println!("cpu: {}", machine.describe_cpu());
    println!("allocator: {}", crate::process::allocator());
    println!(
        "render adapter asked for: {} (--render-adapter or BENCH_RENDER_ADAPTER; the default, \
         software, is Mesa lavapipe: the same pixels on every machine)",
        sim::render::adapter_choice()
    );
    let gpu = sim::render::gpu().context("opening the graphics device")?;
    println!("renderer: {}", gpu.record.describe());
    let mut env = DrivingEnv::new(&sim::Scenario::ring())?;
    let (obs, _) = env.reset(0)?;
    let mean = obs.image.iter().map(|&b| b as f64).sum::<f64>() / obs.image.len() as f64;
    anyhow::ensure!(
        obs.image.iter().any(|&b| b != obs.image[0]),
        "the renderer returned a constant frame"
    );
    println!("renderer: one 64x64 frame rendered, mean level {mean:.1}/255: ok");
    println!(
        "cpu: bf16 support {} (`--set precision=bf16`)",
        agents::precision::cpu_bf16_support()
    );
    match agents::device::DeviceChoice::Cuda.resolve() {
        Ok(_) => println!(
            "cuda: {} device(s) visible to libtorch (`--device cuda`): {}",
            agents::tch::Cuda::device_count(),
            gpu_names().unwrap_or_else(|| "names unknown (nvidia-smi did not answer)".into())
        ),
        Err(e) => println!("cuda: none ({e})"),
    }
    Ok(())
}

/// The GPUs' names as `nvidia-smi` gives them (libtorch's C API has no device-name call).
fn gpu_names() -> Option<String> {
    let out = std::process::Command::new("nvidia-smi")
        .args(["--query-gpu=name,memory.total", "--format=csv,noheader"])
        .output()
        .ok()?;
    let text = String::from_utf8_lossy(&out.stdout);
    let names: Vec<&str> = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    (out.status.success() && !names.is_empty()).then(|| names.join("; "))
}
