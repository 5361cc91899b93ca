//! `bench perf train`: seconds per world-model and imagination update on the workload of
//! `shared/baselines/torch_world_model.py` (Dreamer v1 sizes, fp32), or of an algorithm's
//! preset (SLAC's model and SAC updates included), and the achieved GFLOP/s from the counted
//! conv and matmul FLOPs as a share of the machine's peak of the same precision, with each
//! update's time split by part. The workload itself lives in `agents::perf`.

use agents::device::DeviceChoice;
use agents::perf::{baseline_imagination, baseline_model, PerfResult, PerfSetup, UpdateFigures};
use agents::precision::Precision;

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
    /// The peak GFLOP/s to hold the updates against (e.g. `bench perf peak`'s figure for this
    /// precision); measured here, quickly, when not given.
    #[arg(long, value_parser = positive_rate)]
    pub peak_gflops: Option<f64>,
    /// One JSON line instead of the table.
    #[arg(long)]
    pub json: bool,
}

fn positive_rate(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("`{s}` is not a positive number of GFLOP/s")),
    }
}

/// The ceiling an update is held against: given, or measured here.
struct Peak {
    gflops: f64,
    source: String,
}

fn peak(args: &PerfTrainArgs, setup: &PerfSetup) -> Peak {
    match args.peak_gflops {
        Some(gflops) => Peak {
            gflops,
            source: "--peak-gflops".into(),
        },
        None => {
            let bf16 = setup.precision == Precision::Bf16;
            let rate = agents::roofline::measure_peak(bf16, setup.threads, setup.device, 1024, 3);
            Peak {
                gflops: rate.gflops,
                source: format!("measured: {}", rate.what),
            }
        }
    }
}

/// The networks to time and how the table names them.
struct Networks {
    model: agents::rssm::RssmConfig,
    imagination: agents::imagination::ImaginationConfig,
    label: String,
    /// SLAC's config: its model and SAC updates are timed through the agent instead.
    slac: Option<agents::AgentConfig>,
}

fn networks(args: &PerfTrainArgs) -> anyhow::Result<Networks> {
    let Some(algo) = &args.algo else {
        return Ok(Networks {
            model: baseline_model(),
            imagination: baseline_imagination(args.horizon as i64),
            label: "Dreamer v1 world model as in the PyTorch baseline (depth 32, GRU 200, \
                    stoch 30)"
                .to_string(),
            slac: None,
        });
    };
    let cfg = crate::run::plan::settings::agent_config(algo, &args.preset)?;
    if let agents::AlgoConfig::Slac(s) = &cfg.algorithm {
        let s = &s.slac;
        let label = format!(
            "slac {} networks (z1 {}, z2 {}, depth {}; model batch {}×{}, SAC batch {}×{}; \
             --B/--T/--H are the world-model agents')",
            args.preset, s.z1, s.z2, s.depth, s.model_batch, s.seq_len, s.sac_batch, s.seq_len
        );
        return Ok(Networks {
            model: baseline_model(),
            imagination: baseline_imagination(1),
            label,
            slac: Some(cfg),
        });
    }
    let (model, imag) = cfg
        .algorithm
        .world_model()
        .ok_or_else(|| anyhow::anyhow!("perf train: --algo {algo} has no world model to time"))?;
    let label = format!(
        "{algo} {} networks (deter {}, stoch {}, K={}, {} critic(s))",
        args.preset, model.deter, model.stoch, imag.traj_num, imag.n_critics
    );
    Ok(Networks {
        model: model.clone(),
        imagination: agents::imagination::ImaginationConfig {
            horizon: args.horizon as i64,
            ..imag.clone()
        },
        label,
        slac: None,
    })
}

pub fn run(args: PerfTrainArgs) -> anyhow::Result<()> {
    let Networks {
        model,
        imagination,
        label,
        slac,
    } = networks(&args)?;
    let asked: Precision = toml::Value::String(args.precision.clone())
        .try_into()
        .map_err(|_| {
            anyhow::anyhow!(
                "--precision: `{}` is not auto, fp32 or bf16",
                args.precision
            )
        })?;
    // The peak and the autocast follow what `auto` resolves to here, as a job's would.
    let precision = agents::precision::resolve(asked, args.device)?.precision;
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
    let r = match slac {
        Some(mut cfg) => {
            cfg.precision = precision;
            cfg.threads = args.threads;
            cfg.device = args.device;
            agents::perf::run_slac(&cfg, &setup, args.sanity.max(1))?
        }
        None => agents::perf::run(&setup, args.sanity.max(1)),
    };
    let peak = peak(&args, &setup);
    if args.json {
        println!("{}", json(&args, &label, &r, &peak, &machine));
    } else {
        print_table(&args, &label, &r, &peak);
        println!(
            "machine: {}; allocator {}",
            machine.describe_cpu(),
            crate::process::allocator()
        );
    }
    Ok(())
}

fn json(
    args: &PerfTrainArgs,
    label: &str,
    r: &PerfResult,
    peak: &Peak,
    machine: &crate::machine::Machine,
) -> serde_json::Value {
    let updates: Vec<serde_json::Value> = r
        .updates
        .iter()
        .map(|u| {
            let mut v = serde_json::to_value(u).expect("plain figures");
            v["gflops_per_s"] = u.gflops_per_s().into();
            v["share_of_peak"] = (u.gflops_per_s() / peak.gflops).into();
            v
        })
        .collect();
    let mut line = serde_json::json!({
        "workload": label,
        "algo": args.algo,
        "B": args.batch,
        "T": args.seq_len,
        "H": args.horizon,
        "threads": args.threads,
        "precision": args.precision,
        "cpu_bf16": agents::precision::cpu_bf16_support(),
        "peak_gflops_per_s": peak.gflops,
        "peak_source": peak.source,
        "updates": updates,
        "whole_update_s": r.whole_update_s,
        "imag_actor_update_s": r.imag_actor_update_s,
        "peak_rss_mib": r.peak_rss_mib,
        "sanity_loss_first": r.sanity_loss.0,
        "sanity_loss_last": r.sanity_loss.1,
        "machine": machine.to_json(),
    });
    // The world-model agents' figures under the keys scripts/perf-compare reads.
    for (update, key) in [("world model", "wm"), ("imagination", "imag")] {
        if let Some(u) = r.update(update) {
            line[format!("{key}_update_s")] = u.seconds.into();
            line[format!("{key}_gflops_per_s")] = u.gflops_per_s().into();
        }
    }
    line
}

fn print_table(args: &PerfTrainArgs, label: &str, r: &PerfResult, peak: &Peak) {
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
        "sanity: model loss {:.3} -> {:.3} over {} updates",
        r.sanity_loss.0, r.sanity_loss.1, args.sanity
    );
    println!(
        "peak: {:.1} GFLOP/s {} ({})",
        peak.gflops, args.precision, peak.source
    );
    println!(
        "{:<26} {:>10} {:>7} {:>10} {:>9} {:>8}",
        "update / part", "s/update", "time", "GFLOP", "GFLOP/s", "of peak"
    );
    for u in &r.updates {
        print_update(u, peak.gflops);
    }
    if let Some(s) = r.whole_update_s {
        println!(
            "{:<26} {s:>10.4}   (median of whole calls)",
            "model + SAC update"
        );
    }
    if let Some(s) = r.imag_actor_update_s {
        println!(
            "{:<26} {s:>10.4}   (the actor's half alone: the PyTorch script's imagination \
             step, plus reward/continuation heads and λ-returns)",
            "actor step alone"
        );
    }
    if let Some(m) = r.peak_rss_mib {
        println!("peak resident memory: {m:.0} MiB");
    }
    println!(
        "FLOPs: convs and matmuls counted analytically, forward and backward (a model's \
         backward 2× its forward; imagination's rollout and returns 1×, their networks frozen \
         or behind a stop-gradient); parts' seconds are means, an update's the median."
    );
}

fn print_update(u: &UpdateFigures, peak: f64) {
    let gflops = u.gflops_per_s();
    println!(
        "{:<26} {:>10.4} {:>7} {:>10.2} {:>9.1} {:>7.1}%",
        u.name,
        u.seconds,
        "",
        u.flops / 1e9,
        gflops,
        100.0 * gflops / peak
    );
    let total: f64 = u.parts.iter().map(|p| p.seconds).sum();
    for p in &u.parts {
        let rate = if p.seconds > 0.0 && p.flops > 0.0 {
            format!(
                "{:>9.1} {:>7.1}%",
                p.flops / p.seconds / 1e9,
                100.0 * p.flops / p.seconds / 1e9 / peak
            )
        } else {
            format!("{:>9} {:>8}", "-", "-")
        };
        println!(
            "  {:<24} {:>10.4} {:>6.1}% {:>10.2} {rate}",
            p.name,
            p.seconds,
            100.0 * p.seconds / total.max(f64::MIN_POSITIVE),
            p.flops / 1e9,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use agents::perf::PartFigures;
    use clap::Parser;

    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        args: PerfTrainArgs,
    }

    #[test]
    fn a_peak_is_a_positive_rate() {
        assert_eq!(positive_rate("95.5"), Ok(95.5));
        for bad in ["0", "-1", "NaN", "inf", "fast"] {
            let e = positive_rate(bad).unwrap_err();
            assert!(e.contains(bad), "{e}");
        }
    }

    #[test]
    fn the_json_line_carries_each_update_as_a_share_of_the_peak() {
        let args = Cli::parse_from(["perf", "--peak-gflops", "100"]).args;
        let part = |name, seconds, flops| PartFigures {
            name,
            seconds,
            flops,
        };
        let r = PerfResult {
            updates: vec![UpdateFigures {
                name: "world model",
                seconds: 2.0,
                flops: 50e9,
                parts: vec![part("encoder", 0.5, 20e9), part("backward", 1.5, 30e9)],
            }],
            imag_actor_update_s: None,
            whole_update_s: None,
            sanity_loss: (2.0, 1.0),
            peak_rss_mib: None,
        };
        let peak = Peak {
            gflops: args.peak_gflops.unwrap(),
            source: "--peak-gflops".into(),
        };
        let machine = crate::machine::Machine::probe(1, "cpu", false);
        let line = json(&args, "test", &r, &peak, &machine);
        let wm = &line["updates"][0];
        assert_eq!(wm["gflops_per_s"], 25.0);
        assert_eq!(wm["share_of_peak"], 0.25);
        assert_eq!(wm["parts"][1]["name"], "backward");
        assert_eq!(line["wm_update_s"], 2.0);
        assert_eq!(line["peak_gflops_per_s"], 100.0);
    }
}
