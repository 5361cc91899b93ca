//! DreamerV3 (`algos/dreamerv3.rs`) through the agent interface, on a one-number task: it
//! learns the state and the reward, beats the random policy when trained online, a checkpoint
//! gives back the same actions and the same next update, and its NaN guards name the
//! component. Its components (symlog, two-hot, free bits, unimix, return normalisation,
//! replay returns) are tested in the module itself.

use agents::config::{AgentConfig, Algo, Preset};
use agents::spec::{Action, ActionSpec, Mode, ObsSpec, Observation, Transition};
use agents::Agent;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn agent(overrides: &[&str]) -> Box<dyn Agent> {
    let mut sets = vec!["precision=fp32"];
    sets.extend_from_slice(overrides);
    let cfg = AgentConfig::preset(Algo::DreamerV3, Preset::Smoke)
        .with_overrides(&sets)
        .unwrap();
    let mut a = agents::build(&cfg, &ObsSpec::state_only(1), &ActionSpec::default()).unwrap();
    let mut random = random_policy(3);
    for e in 0..12 {
        centre_episode(a.as_mut(), start(e), &mut random);
    }
    a
}

/// A seeded uniform random policy (both action components alike).
fn random_policy(seed: u64) -> impl FnMut(&mut dyn Agent, &Observation) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    move |_: &mut dyn Agent, _: &Observation| vec![rng.random_range(-1.0..1.0f32); 2]
}

/// Episode e's start: nine positions spread over [-1, 1].
fn start(e: usize) -> f32 {
    -1.0 + 2.0 * (e % 9) as f32 / 8.0
}

fn first_obs() -> Observation {
    Observation {
        image: vec![],
        state: vec![0.4],
        is_first: true,
    }
}

/// Stated factors: within 150 model updates on random-policy episodes the state
/// reconstruction loss falls below 30 % of its start, and the two-hot reward loss (from
/// ln 31 ≈ 3.4 nats, uniform over the bins) below half of it.
#[test]
fn dreamerv3_learns_the_state_and_the_reward_and_acts_from_them() {
    tch::set_num_threads(1);
    let mut a = agent(&["dreamerv3.model_lr=0.001"]);
    let first = a.train_model(2).unwrap();
    a.train_model(150).unwrap();
    let last = a.train_model(5).unwrap();
    let (r0, r1) = (first.loss_recon.unwrap(), last.loss_recon.unwrap());
    assert!(
        r1 < 0.3 * r0,
        "state reconstruction loss {r0:.4} -> {r1:.4}"
    );
    let (w0, w1) = (first.loss_reward.unwrap(), last.loss_reward.unwrap());
    eprintln!("reconstruction {r0:.4} -> {r1:.4}, reward {w0:.3} -> {w1:.3}");
    assert!(w1 < 0.5 * w0, "reward loss {w0:.4} -> {w1:.4}");
    // A full update (model, actor, critic) and acting work from states alone.
    let m = a.train(2).unwrap();
    for v in [m.loss_actor, m.loss_critic1, m.value_mean, m.entropy] {
        assert!(v.is_some_and(f64::is_finite), "{m:?}");
    }
    let act = a.act(&first_obs(), Mode::Eval).unwrap();
    assert_eq!(act.0.len(), 2);
    assert!(act.0.iter().all(|x| x.is_finite() && x.abs() <= 1.0));
}

/// The bits of the actions along six steps of one episode.
fn actions(a: &mut dyn Agent, mode: Mode) -> Vec<Vec<u32>> {
    let mut env = Centre { x: 0.7 };
    (0..6)
        .map(|t| {
            let act = a.act(&env.obs(t == 0), mode).unwrap();
            env.step(&act.0);
            act.0.iter().map(|x| x.to_bits()).collect()
        })
        .collect()
}

#[test]
fn a_checkpoint_gives_back_the_same_actions_and_the_same_next_update() {
    tch::set_num_threads(1);
    let mut a = agent(&[]);
    a.train(3).unwrap();
    let dir = std::env::temp_dir().join(format!("dreamerv3-ckpt-{}", std::process::id()));
    a.save(&dir).unwrap();
    let mut b = agent(&[]);
    b.load(&dir).unwrap();
    for mode in [Mode::Eval, Mode::Explore] {
        assert_eq!(
            actions(a.as_mut(), mode),
            actions(b.as_mut(), mode),
            "{mode:?}"
        );
    }
    let (ma, mb) = (a.train(1).unwrap(), b.train(1).unwrap());
    assert_eq!(ma, mb, "the next update differs after load");
    // The return normaliser and the slow critic are part of the checkpoint.
    for file in ["actor", "critics", "slow_critic", "world_model"] {
        assert!(dir.join(format!("{file}.safetensors")).exists(), "{file}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// A task no correct agent can fail: the state is a position x, the second action component
/// moves it (x += 0.3·a), and the reward is 1 − x². Episodes of 15 steps from x ∈ ±1.
struct Centre {
    x: f32,
}

impl Centre {
    fn obs(&self, first: bool) -> Observation {
        Observation {
            image: vec![],
            state: vec![self.x],
            is_first: first,
        }
    }

    fn step(&mut self, a: &[f32]) -> f32 {
        self.x = (self.x + 0.3 * a[1].clamp(-1.0, 1.0)).clamp(-3.0, 3.0);
        1.0 - self.x * self.x
    }
}

const CENTRE_LEN: usize = 15;

/// Mean return of `episodes` episodes from evenly spread starts, actions from `policy`.
fn centre_return(episodes: usize, mut policy: impl FnMut(&Observation) -> Vec<f32>) -> f32 {
    let mut total = 0.0;
    for e in 0..episodes {
        let mut env = Centre {
            x: -1.0 + 2.0 * e as f32 / (episodes - 1) as f32,
        };
        let mut obs = env.obs(true);
        for _ in 1..CENTRE_LEN {
            let a = policy(&obs);
            total += env.step(&a);
            obs = env.obs(false);
        }
    }
    total / episodes as f32
}

/// Records one episode from `x0` with actions from `policy`.
fn centre_episode(
    agent: &mut dyn Agent,
    x0: f32,
    mut policy: impl FnMut(&mut dyn Agent, &Observation) -> Vec<f32>,
) {
    let mut env = Centre { x: x0 };
    let mut obs = env.obs(true);
    agent.observe(&Transition::first(obs.clone(), 2)).unwrap();
    for t in 1..CENTRE_LEN {
        let a = policy(agent, &obs);
        let reward = env.step(&a);
        obs = env.obs(false);
        let transition = Transition {
            obs: obs.clone(),
            action: Action(a),
            reward,
            terminated: false,
            truncated: t + 1 == CENTRE_LEN,
        };
        agent.observe(&transition).unwrap();
    }
}

/// Trains the smoke preset online on the centring task: 20 random episodes and 200 model
/// updates, then `rounds` rounds of 3 exploring episodes and 40 updates. Returns the
/// evaluation return after each round.
fn centre_training(overrides: &[&str], rounds: usize) -> Vec<f32> {
    let mut sets = vec![
        "precision=fp32",
        "dreamerv3.model_lr=0.001",
        "dreamerv3.free_nats=0",
        "dreamerv3.critic_lr=0.001",
    ];
    sets.extend_from_slice(overrides);
    let cfg = AgentConfig::preset(Algo::DreamerV3, Preset::Smoke)
        .with_overrides(&sets)
        .unwrap();
    let mut agent = agents::build(&cfg, &ObsSpec::state_only(1), &ActionSpec::default()).unwrap();
    let mut random = random_policy(1);
    for e in 0..20 {
        centre_episode(agent.as_mut(), start(e), &mut random);
    }
    agent.train_model(200).unwrap();
    (0..rounds)
        .map(|round| {
            for e in 0..3 {
                centre_episode(agent.as_mut(), start(3 * round + e), |a, obs| {
                    a.act(obs, Mode::Explore).unwrap().0
                });
            }
            agent.train(40).unwrap();
            agent.begin_evaluation(round as u64);
            centre_return(9, |obs| agent.act(obs, Mode::Eval).unwrap().0)
        })
        .collect()
}

/// Stated margin: the median over three seeds of the evaluation return after training is at
/// least 3 above the random policy's mean (about 3; the best policy's is about 13). The learning
/// rates are raised so that this takes seconds; free bits are off, as in LVM's and Dreamer's
/// smoke preset (a one-number state carries less than 1 nat); the pre-tanh penalty is the `cpu`
/// preset's (without it the actor's mean saturates on some seeds and drives into a wall).
#[test]
fn dreamerv3_beats_the_random_policy_on_a_task_it_cannot_fail() {
    tch::set_num_threads(1);
    let mut finals: Vec<f32> = (0..3)
        .map(|seed| {
            let seed = format!("seed={seed}");
            let sets = [
                seed.as_str(),
                "dreamerv3.actor_lr=0.0003",
                "dreamerv3.preact_penalty=0.1",
            ];
            let returns = centre_training(&sets, 8);
            eprintln!("{seed}: evaluation returns by round {returns:.1?}");
            returns[returns.len() - 1]
        })
        .collect();
    finals.sort_by(f32::total_cmp);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let random: f32 = (0..10)
        .map(|_| centre_return(9, |_| vec![rng.random_range(-1.0..1.0f32); 2]))
        .sum::<f32>()
        / 10.0;
    eprintln!(
        "median {:.2} vs the random policy's mean {random:.2}",
        finals[1]
    );
    assert!(
        finals[1] > random + 3.0,
        "final returns {finals:.2?} vs the random policy's {random:.2}"
    );
}

/// A NaN in any of DreamerV3's losses is an error naming its component, and training goes on
/// once the hook is spent.
#[test]
fn an_injected_nan_names_its_component() {
    tch::set_num_threads(1);
    let mut a = agent(&[]);
    a.train(1).unwrap();
    for component in ["world_model", "actor", "critic1"] {
        a.inject_nan(0, component).unwrap();
        match a.train(1) {
            Err(agents::AgentError::NonFinite { component: c, .. }) => assert_eq!(c, component),
            other => panic!("{component}: {other:?}"),
        }
        a.train(1).expect("clean again");
    }
    assert!(
        a.inject_nan(0, "critic2").is_err(),
        "DreamerV3 has one critic"
    );
}
