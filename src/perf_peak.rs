//! `bench perf peak`: this machine's achievable GFLOP/s through libtorch (large fp32 and bf16
//! matmuls and convolutions), the ceiling `bench perf train` can be held against. The kernels
//! themselves live in `agents::roofline`.

use agents::device::DeviceChoice;

#[derive(clap::Args, Debug)]
pub struct PerfPeakArgs {
    /// libtorch intra-op threads (a `bench run` job uses 1).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(i32).range(1..))]
    pub threads: i32,
    /// Side of the square matmuls.
    #[arg(long, default_value_t = 1024, value_parser = clap::value_parser!(i64).range(64..=8192))]
    pub size: i64,
    /// Timed repetitions of each kernel (the best is kept: the peak is what the machine can do).
    #[arg(long, default_value_t = 5, value_parser = crate::perf_sim::positive)]
    pub reps: usize,
    #[arg(long, default_value = "cpu")]
    pub device: DeviceChoice,
    /// One JSON line instead of the table.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: PerfPeakArgs) -> anyhow::Result<()> {
    let device = args.device.resolve()?;
    let machine =
        crate::machine::Machine::probe(args.threads, &format!("{device:?}").to_lowercase(), false);
    let peak = agents::roofline::measure(args.threads, device, args.size, args.reps);
    if args.json {
        let line = serde_json::json!({
            "threads": args.threads,
            "peak": peak,
            "fp32_gflops_per_s": peak.fp32(),
            "bf16_gflops_per_s": peak.bf16(),
            "cpu_bf16": agents::precision::cpu_bf16_support(),
            "machine": machine.to_json(),
        });
        println!("{line}");
        return Ok(());
    }
    println!("{:<58} {:>10}", "kernel", "GFLOP/s");
    for r in [
        &peak.fp32_matmul,
        &peak.fp32_conv,
        &peak.bf16_matmul,
        &peak.bf16_conv,
    ] {
        println!("{:<58} {:>10.1}", r.what, r.gflops);
    }
    println!(
        "peak: fp32 {:.1} GFLOP/s, bf16 {:.1} GFLOP/s on {} thread(s) (CPU bf16: {})",
        peak.fp32(),
        peak.bf16(),
        args.threads,
        agents::precision::cpu_bf16_support()
    );
    println!("machine: {}", machine.describe_cpu());
    Ok(())
}
