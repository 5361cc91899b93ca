//! The agents on a CUDA device. Each test runs where libtorch sees a GPU and otherwise prints
//! why it is skipped (`cargo test -- --nocapture` shows it) and passes: CI has no GPU.

use agents::config::{AgentConfig, Algo, Preset};
use agents::device::DeviceChoice;
use agents::spec::{Action, ActionSpec, Mode, ObsSpec, Observation, Transition};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// True where CUDA can be used; otherwise says why not.
fn cuda_or_skip(test: &str) -> bool {
    match DeviceChoice::Cuda.resolve() {
        Ok(_) => true,
        Err(why) => {
            eprintln!("{test}: skipped, no CUDA: {why}");
            false
        }
    }
}

/// Short episodes of random frames and actions: enough for updates to run, not to learn.
fn random_episodes(n: usize, len: usize, seed: u64) -> Vec<Transition> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut frame = |first| Observation {
        image: (0..64 * 64 * 3).map(|_| rng.random::<u8>()).collect(),
        state: vec![],
        is_first: first,
    };
    let mut out = Vec::new();
    for _ in 0..n {
        out.push(Transition::first(frame(true), 2));
        for t in 1..len {
            out.push(Transition {
                obs: frame(false),
                action: Action(vec![0.5, -0.25]),
                reward: 0.1,
                terminated: false,
                truncated: t + 1 == len,
            });
        }
    }
    out
}

fn on_cuda(algo: Algo, precision: &str) -> AgentConfig {
    AgentConfig::preset(algo, Preset::Smoke)
        .with_overrides(&["device=cuda", &format!("precision={precision}")])
        .unwrap()
}

#[test]
fn every_algorithm_trains_and_acts_on_cuda_in_fp32_and_bf16() {
    if !cuda_or_skip("every_algorithm_trains_and_acts_on_cuda_in_fp32_and_bf16") {
        return;
    }
    for algo in Algo::ALL {
        for precision in ["fp32", "bf16"] {
            let cfg = on_cuda(algo, precision);
            let mut agent = agents::build(&cfg, &ObsSpec::default(), &ActionSpec::default())
                .unwrap_or_else(|e| panic!("{algo} {precision}: {e}"));
            for t in random_episodes(3, 20, 1) {
                agent.observe(&t).unwrap();
            }
            agent.train_model(2).unwrap();
            let metrics = agent.train(3).unwrap();
            for (name, value) in agents::Metrics::COLUMNS.iter().zip(metrics.values()) {
                if let Some(v) = value {
                    assert!(v.is_finite(), "{algo} {precision}: {name} = {v}");
                }
            }
            let obs = &random_episodes(1, 1, 2)[0].obs;
            let action = agent.act(obs, Mode::Explore).unwrap();
            assert_eq!(action.0.len(), 2, "{algo} {precision}");
            assert!(action.0.iter().all(|a| a.is_finite()), "{algo}: {action:?}");
        }
    }
}

#[test]
fn a_checkpoint_made_on_cuda_acts_the_same_on_the_cpu() {
    if !cuda_or_skip("a_checkpoint_made_on_cuda_acts_the_same_on_the_cpu") {
        return;
    }
    let dir = std::env::temp_dir().join(format!("agents-cuda-ckpt-{}", std::process::id()));
    let cuda_cfg = on_cuda(Algo::Lvm, "fp32");
    let mut on_gpu = agents::build(&cuda_cfg, &ObsSpec::default(), &ActionSpec::default()).unwrap();
    for t in random_episodes(3, 20, 1) {
        on_gpu.observe(&t).unwrap();
    }
    on_gpu.train(2).unwrap();
    on_gpu.save(&dir).unwrap();
    let cpu_cfg = AgentConfig {
        device: DeviceChoice::Cpu,
        ..cuda_cfg
    };
    let mut on_cpu = agents::build(&cpu_cfg, &ObsSpec::default(), &ActionSpec::default()).unwrap();
    on_cpu.load(&dir).unwrap();
    let obs = &random_episodes(1, 1, 2)[0].obs;
    let (a, b) = (
        on_gpu.act(obs, Mode::Eval).unwrap(),
        on_cpu.act(obs, Mode::Eval).unwrap(),
    );
    std::fs::remove_dir_all(&dir).ok();
    for (x, y) in a.0.iter().zip(&b.0) {
        assert!((x - y).abs() < 1e-3, "cuda {a:?} vs cpu {b:?}");
    }
}
