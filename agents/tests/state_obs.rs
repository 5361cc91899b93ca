//! State observations (issue 19): with a spec that has no image, LVM's world model learns the
//! state vector through its MLP encoder and decoder and acts from it; SLAC refuses it.

use agents::config::{AgentConfig, Algo, Preset};
use agents::spec::{Action, ActionSpec, Mode, ObsSpec, Observation, Transition};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const DIM: usize = 4;

/// Toy lane keeping in state form: [offset m, heading rad, speed m/s, steer rad], steering
/// turns the heading, the heading moves the offset; reward penalises the offset.
fn state_episodes(n: usize, len: usize, seed: u64) -> Vec<Transition> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for _ in 0..n {
        let mut s = [
            rng.random_range(-0.5..0.5f32),
            rng.random_range(-0.1..0.1f32),
            rng.random_range(8.0..12.0f32),
            0.0,
        ];
        let obs = |s: [f32; DIM], first| Observation {
            image: vec![],
            state: s.to_vec(),
            is_first: first,
        };
        out.push(Transition::first(obs(s, true), 2));
        for t in 1..len {
            let a = [
                rng.random_range(-1.0..1.0f32),
                rng.random_range(-1.0..1.0f32),
            ];
            s[3] = 0.4 * a[1];
            s[1] = (s[1] + 0.1 * s[3]).clamp(-0.5, 0.5);
            s[0] += 0.05 * s[2] * s[1];
            s[2] = (s[2] + 0.1 * a[0]).clamp(0.0, 15.0);
            out.push(Transition {
                obs: obs(s, false),
                action: Action(a.to_vec()),
                reward: 1.0 - s[0] * s[0],
                terminated: false,
                truncated: t + 1 == len,
            });
        }
    }
    out
}

fn smoke(algo: Algo) -> AgentConfig {
    AgentConfig::preset(algo, Preset::Smoke)
}

#[test]
fn lvm_learns_a_state_vector_and_acts_from_it() {
    tch::set_num_threads(1);
    let spec = ObsSpec::state_only(DIM);
    let mut agent = agents::build(&smoke(Algo::Lvm), &spec, &ActionSpec::default()).unwrap();
    for t in state_episodes(6, 30, 3) {
        agent.observe(&t).unwrap();
    }
    let first = agent.train_model(2).unwrap().loss_recon.unwrap();
    agent.train_model(80).unwrap();
    let last = agent.train_model(5).unwrap().loss_recon.unwrap();
    assert!(
        last < 0.3 * first,
        "state reconstruction loss {first:.4} -> {last:.4}"
    );
    // A full update (model and imagination) and acting work from states alone.
    let m = agent.train(2).unwrap();
    assert!(m.loss_actor.is_some_and(f64::is_finite));
    let obs = Observation {
        image: vec![],
        state: vec![0.1, 0.0, 10.0, 0.0],
        is_first: true,
    };
    let a = agent.act(&obs, Mode::Eval).unwrap();
    assert_eq!(a.0.len(), 2);
    assert!(a.0.iter().all(|x| x.is_finite() && x.abs() <= 1.0));
    // A state model has no frames to show.
    assert!(agent.reconstruct(&[], &[], 0).unwrap().is_none());
    // Its checkpoint round-trips: the same evaluation action after loading.
    let dir = std::env::temp_dir().join(format!("agents-state-obs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    agent.save(&dir).unwrap();
    let mut again = agents::build(&smoke(Algo::Lvm), &spec, &ActionSpec::default()).unwrap();
    again.load(&dir).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    agent.begin_evaluation(7);
    again.begin_evaluation(7);
    assert_eq!(
        agent.act(&obs, Mode::Eval).unwrap(),
        again.act(&obs, Mode::Eval).unwrap()
    );
}

#[test]
fn slac_refuses_state_observations_and_a_spec_needs_an_image_or_a_state() {
    let err = agents::build(
        &smoke(Algo::Slac),
        &ObsSpec::state_only(DIM),
        &ActionSpec::default(),
    )
    .err()
    .expect("SLAC refuses a state-only spec");
    assert!(
        err.to_string().contains("SLAC learns from camera images"),
        "{err}"
    );
    let err = agents::build(
        &smoke(Algo::Dreamer),
        &ObsSpec::state_only(0),
        &ActionSpec::default(),
    )
    .err()
    .expect("an empty spec is refused");
    assert!(
        err.to_string().contains("neither an image nor a state"),
        "{err}"
    );
}
