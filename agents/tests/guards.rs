//! Numerical guards (issue 7, item 4): a NaN injected into any component's loss, or a NaN
//! gradient, is reported at that update with the component named, and no optimiser step of
//! that update reaches the weights.

use agents::config::{AgentConfig, Algo, Preset};
use agents::optim::Adam;
use agents::spec::{Action, ActionSpec, ObsSpec, Observation, Transition};
use agents::{Agent, AgentError};
use tch::{nn, Kind, Tensor};

/// A few short episodes of random frames and actions: enough for the smoke batches.
fn filled(algo: Algo) -> Box<dyn Agent> {
    tch::set_num_threads(1);
    let cfg = AgentConfig::preset(algo, Preset::Smoke);
    let mut agent =
        agents::build(&cfg, &ObsSpec::default(), &ActionSpec::default()).expect("smoke builds");
    let frame = |t: usize| Observation {
        image: (0..64 * 64 * 3)
            .map(|i| ((i * 7 + t * 13) % 251) as u8)
            .collect(),
        state: vec![],
        is_first: t == 0,
    };
    for _ in 0..6 {
        agent.observe(&Transition::first(frame(0), 2)).unwrap();
        for t in 1..40 {
            let s = (t as f32 * 0.37).sin();
            agent
                .observe(&Transition {
                    obs: frame(t),
                    action: Action(vec![s, -s]),
                    reward: s,
                    terminated: false,
                    truncated: t == 39,
                })
                .unwrap();
        }
    }
    agent
}

/// Everything the agent saves (weights, optimiser moments, RNGs), as bytes per file.
fn snapshot(agent: &mut dyn Agent) -> Vec<(String, Vec<u8>)> {
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let dir = std::env::temp_dir().join(format!(
        "agents-guards-{}-{}",
        std::process::id(),
        N.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
    ));
    agent.save(&dir).unwrap();
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "safetensors"))
        .map(|p| (p.display().to_string(), std::fs::read(&p).unwrap()))
        .collect();
    std::fs::remove_dir_all(&dir).unwrap();
    files.sort();
    files.iter_mut().for_each(|(n, _)| {
        *n = n.rsplit('/').next().unwrap().to_string();
    });
    files
}

fn nonfinite_component(err: AgentError) -> String {
    match err {
        AgentError::NonFinite { component, .. } => component,
        other => panic!("expected a non-finite error, got {other}"),
    }
}

#[test]
fn an_injected_nan_names_its_component_and_leaves_the_weights_as_they_were() {
    let cases: [(Algo, &[&str]); 3] = [
        (Algo::Lvm, &["world_model", "actor", "critic1", "critic2"]),
        (Algo::Dreamer, &["world_model", "actor", "critic1"]),
        (
            Algo::Slac,
            &["latent_model", "actor", "critic1", "critic2", "alpha"],
        ),
    ];
    for (algo, components) in cases {
        let mut agent = filled(algo);
        agent.train(1).expect("a clean update");
        for component in components {
            // The poison hits the second update of this call: the first must go through.
            agent.inject_nan(1, component).unwrap();
            let before_first = snapshot(agent.as_mut());
            let err = agent.train(2).expect_err("the NaN must be caught");
            assert_eq!(nonfinite_component(err), *component, "{algo}");
            assert_ne!(
                before_first,
                snapshot(agent.as_mut()),
                "{algo}/{component}: the first, clean update was applied"
            );
            // Poisoned at the very next update: nothing of the update may be applied for
            // the model (it is first); later components may follow an applied model step.
            agent.inject_nan(0, component).unwrap();
            let before = snapshot(agent.as_mut());
            let err = agent.train(1).expect_err("the NaN must be caught");
            assert_eq!(nonfinite_component(err), *component, "{algo}");
            let after = snapshot(agent.as_mut());
            let model = ["world_model", "latent_model", "model"];
            let own: Vec<_> = before
                .iter()
                .zip(&after)
                .filter(|((name, _), _)| {
                    let stem = name.split('.').next().unwrap();
                    match *component {
                        "critic1" | "critic2" => stem == "critics" || stem == "target_critics",
                        c if model.contains(&c) => true, // first in the update: nothing moved
                        c => stem == c,
                    }
                })
                .collect();
            assert!(!own.is_empty(), "{algo}/{component}: no files compared");
            for ((name, a), (_, b)) in own {
                assert!(
                    a == b,
                    "{algo}/{component}: {name} changed by a poisoned update"
                );
            }
            // The hook is spent: training goes on.
            agent.train(1).expect("clean again");
        }
        assert!(agent.inject_nan(0, "decoder").is_err(), "unknown component");
        let m = agent.train(1).unwrap();
        assert!(m.values().iter().flatten().all(|v| v.is_finite()));
    }
}

#[test]
fn a_nan_gradient_is_refused_before_the_step_and_named() {
    let vs = nn::VarStore::new(tch::Device::Cpu);
    let w = vs
        .root()
        .sub("critic1")
        .var("w", &[3], nn::Init::Const(1.0));
    let mut opt = Adam::new(&vs, 1e-2, 1e-8, Some(10.0)).named("critics");
    // A finite loss whose gradient is NaN: sqrt at 0 has an infinite slope, times 0 → NaN.
    let loss = (w.shallow_clone() - 1.0).sqrt().sum(Kind::Float) * 1.0;
    let err = opt.backward_step(&loss).expect_err("a NaN gradient");
    let text = err.to_string();
    assert!(
        text.contains("critic2") && text.contains("gradient"),
        "{text}"
    );
    assert!(w.equal(&Tensor::ones([3], (Kind::Float, tch::Device::Cpu))));
    // A NaN loss is refused before its backward pass.
    let err = opt
        .backward_step(&(w.sum(Kind::Float) * f64::NAN))
        .expect_err("a NaN loss");
    assert!(err.to_string().contains("loss"), "{err}");
    assert_eq!(opt.step, 0, "no step was counted");
}
