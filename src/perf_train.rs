//! `bench perf train`: seconds per world-model and imagination update on the workload of
//! `shared/baselines/torch_world_model.py` (Dreamer v1 sizes, fp32), and the achieved GFLOP/s
//! from the counted conv and matmul FLOPs. The workload itself lives in `agents::perf`.

use agents::device::DeviceChoice;
use agents::perf::{baseline_imagination, baseline_model, run as run_workload, PerfSetup};

#[derive(clap::Args, Debug)]
pub struct PerfTrainArgs {
    /// Sequences per batch (the paper's size is 50).
    #[arg(long = "B", default_value_t = 16, value_parser = crate::perf_sim::positive)]
    pub batch: usize,
    /// Steps per sequence.
    #[arg(long = "T", default_value_t = 50, value_parser = crate::perf_sim::positive)]
    pub seq_len: usize,
    /// Imagination horizon.
    #[arg(long = "H", default_value_t = 15, value_parser = crate::perf_sim::positive)]
    pub horizon: usize,
    /// Timed repetitions (the median is reported) and untimed warm-up updates.
    #[arg(long, default_value_t = 5, value_parser = crate::perf_sim::positive)]
    pub reps: usize,
    #[arg(long, default_value_t = 2)]
    pub warmup: usize,
    /// World-model updates on the fixed batch before timing, to check the loss falls.
    #[arg(long, default_value_t = 20)]
    pub sanity: usize,
    /// libtorch intra-op threads (the baseline uses 2).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(i32).range(1..))]
    pub threads: i32,
    #[arg(long, default_value = "cpu")]
    pub device: DeviceChoice,
    /// fp32, or bf16 mixed precision (CPU autocast; fp32 master weights).
    #[arg(long, default_value = "fp32")]
    pub precision: String,
    /// Time an algorithm's own networks from a preset instead of the baseline's
    /// (e.g. `--algo lvm --preset paper`: deter 256, stoch 60, K = 4, two critics).
    #[arg(long)]
    pub algo: Option<String>,
    #[arg(long, default_value = "paper")]
    pub preset: String,
    /// One JSON line instead of the table.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: PerfTrainArgs) -> anyhow::Result<()> {
    let (model, imagination, label) = match &args.algo {
        None => (
            baseline_model(),
            baseline_imagination(args.horizon as i64),
            "Dreamer v1 world model as in the PyTorch baseline (depth 32, GRU 200, stoch 30)"
                .to_string(),
        ),
        Some(algo) => {
            let cfg = crate::run::plan::settings::agent_config(algo, &args.preset)?;
            let (model, imag) = cfg.algorithm.world_model().ok_or_else(|| {
                anyhow::anyhow!("perf train times world-model agents: --algo lvm or dreamer")
            })?;
            let (model, imag) = (model.clone(), imag.clone());
            let label = format!(
                "{algo} {} networks (deter {}, stoch {}, K={}, {} critic(s))",
                args.preset, model.deter, model.stoch, imag.traj_num, imag.n_critics
            );
            (
                model,
                agents::imagination::ImaginationConfig {
                    horizon: args.horizon as i64,
                    ..imag
                },
                label,
            )
        }
    };
    let precision: agents::precision::Precision = toml::Value::String(args.precision.clone())
        .try_into()
        .map_err(|_| anyhow::anyhow!("--precision: `{}` is not fp32 or bf16", args.precision))?;
    let setup = PerfSetup {
        model,
        imagination,
        batch: args.batch as i64,
        seq_len: args.seq_len as i64,
        horizon: args.horizon as i64,
        reps: args.reps,
        warmup: args.warmup,
        threads: args.threads,
        device: args.device.resolve()?,
        precision,
        camera_layout: args.algo.is_some(),
    };
    let machine = crate::machine::Machine::probe(
        args.threads,
        &format!("{:?}", setup.device).to_lowercase(),
        true,
    );
    let r = run_workload(&setup, args.sanity.max(1));
    let wm_gflops = r.wm_flops / r.wm_update_s / 1e9;
    let imag_gflops = r.imag_flops / r.imag_update_s / 1e9;
    if args.json {
        let line = serde_json::json!({
            "workload": label,
            "B": args.batch,
            "T": args.seq_len,
            "H": args.horizon,
            "threads": args.threads,
            "precision": args.precision,
            "cpu_bf16": agents::precision::cpu_bf16_support(),
            "wm_update_s": r.wm_update_s,
            "imag_update_s": r.imag_update_s,
            "imag_actor_update_s": r.imag_actor_update_s,
            "wm_gflops_per_s": wm_gflops,
            "imag_gflops_per_s": imag_gflops,
            "peak_rss_mib": r.peak_rss_mib,
            "sanity_loss_first": r.sanity_loss.0,
            "sanity_loss_last": r.sanity_loss.1,
            "machine": machine.to_json(),
        });
        println!("{line}");
    } else {
        println!(
            "workload: {label}, B={} T={} H={}, {}, {} threads (CPU bf16: {})",
            args.batch,
            args.seq_len,
            args.horizon,
            args.precision,
            args.threads,
            agents::precision::cpu_bf16_support()
        );
        println!(
            "sanity: world-model loss {:.3} -> {:.3} over {} updates on a fixed batch",
            r.sanity_loss.0, r.sanity_loss.1, args.sanity
        );
        println!(
            "{:<22} {:>12} {:>12} {:>10}",
            "update", "s/update", "GFLOP", "GFLOP/s"
        );
        println!(
            "{:<22} {:>12.4} {:>12.1} {:>10.1}",
            "world model",
            r.wm_update_s,
            r.wm_flops / 1e9,
            wm_gflops
        );
        println!(
            "{:<22} {:>12.4} {:>12.1} {:>10.1}",
            "imagination",
            r.imag_update_s,
            r.imag_flops / 1e9,
            imag_gflops
        );
        println!(
            "{:<22} {:>12.4}   (the actor's half alone: the PyTorch script's imagination \
             step, plus reward/continuation heads and λ-returns)",
            "  actor step alone", r.imag_actor_update_s
        );
        if let Some(m) = r.peak_rss_mib {
            println!("peak resident memory: {m:.0} MiB");
        }
        println!(
            "FLOPs: convs and matmuls counted analytically; world model forward × 3 for \
             forward + backward, imagination forward × 2 (frozen model and critics)."
        );
        println!("machine: {}", machine.describe_cpu());
    }
    Ok(())
}
