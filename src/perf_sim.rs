//! `bench perf sim`: env-steps/s with the camera (one env, and a VecEnv of 16) and physics alone.

use anyhow::Result;
use sim::env::{Action, Car, Env, World};
use sim::policy::{LaneFollow, Policy};
use sim::{scenario, DrivingEnv, VecEnv};
use std::time::Instant;

#[derive(clap::Args, Debug)]
pub struct PerfSimArgs {
    #[arg(long, default_value = scenario::DEFAULT_SCENARIO)]
    pub scenario: String,
    /// Env steps per measurement (each of the three).
    #[arg(long, default_value_t = 4000, value_parser = clap::value_parser!(u64).range(1..))]
    pub steps: u64,
    /// Size of the batched env.
    #[arg(long, default_value_t = 16, value_parser = positive)]
    pub vec: usize,
    #[arg(long)]
    pub json: bool,
}

/// A count of at least 1 (clap's ranged parsers stop at u64).
pub fn positive(raw: &str) -> Result<usize, String> {
    match raw.trim().parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        Ok(_) => Err("must be at least 1".into()),
        Err(e) => Err(format!("`{raw}`: {e}")),
    }
}

pub fn run(args: PerfSimArgs) -> Result<()> {
    let loaded = scenario::load(&args.scenario)?;
    let sc = &loaded.scenario;

    // One env, camera on.
    let mut env = DrivingEnv::new(sc)?;
    let mut policy = LaneFollow::new(sc);
    let (_, mut info) = env.reset(0)?;
    let t = Instant::now();
    for k in 0..args.steps {
        let s = env.step(&policy.act(&info))?;
        info = s.info;
        if s.terminated || s.truncated {
            info = env.reset(k + 1)?.1;
        }
    }
    let single = args.steps as f64 / t.elapsed().as_secs_f64();

    // A batch, camera on, one render submission per batch step.
    let mut venv = VecEnv::new(sc, args.vec)?;
    let mut policies: Vec<_> = (0..args.vec).map(|_| LaneFollow::new(sc)).collect();
    let mut infos: Vec<_> = venv.reset(0)?.into_iter().map(|(_, i)| i).collect();
    let batches = args.steps.div_ceil(args.vec as u64);
    let t = Instant::now();
    for _ in 0..batches {
        let actions: Vec<Action> = policies
            .iter_mut()
            .zip(&infos)
            .map(|(p, i)| p.act(i))
            .collect();
        infos = venv.step(&actions)?.into_iter().map(|s| s.info).collect();
    }
    let vec_rate = (batches * args.vec as u64) as f64 / t.elapsed().as_secs_f64();

    // Physics, reward and Frenet queries alone.
    let mut car = Car::new(World::new(sc));
    let mut info = car.reset(0);
    let physics_steps = args.steps * 5;
    let t = Instant::now();
    for k in 0..physics_steps {
        car.advance(&policy.act(&info))?;
        info = *car.info();
        if car.done() {
            info = car.reset(k + 1);
        }
    }
    let physics = physics_steps as f64 / t.elapsed().as_secs_f64();

    if args.json {
        println!(
            "{}",
            serde_json::json!({
                "scenario": sc.id,
                "env_steps_per_s_1": single,
                "env_steps_per_s_vec16": vec_rate,
                "vec_size": args.vec,
                "physics_steps_per_s": physics,
                "substeps": sc.vehicle.substeps,
                "dynamics": format!("{:?}", sc.vehicle.model).to_lowercase(),
                "machine": crate::machine::Machine::probe(0, "none", true).to_json(),
            })
        );
    } else {
        println!(
            "scenario {} ({:?} dynamics, {} sub-steps)",
            sc.id, sc.vehicle.model, sc.vehicle.substeps
        );
        println!("{:<34} {:>12}", "measurement", "steps/s");
        println!("{:<34} {:>12.0}", "1 env, camera on", single);
        println!(
            "{:<34} {:>12.0}",
            format!("VecEnv of {}, camera on", args.vec),
            vec_rate
        );
        println!("{:<34} {:>12.0}", "physics + reward, no camera", physics);
    }
    Ok(())
}
