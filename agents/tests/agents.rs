//! Behavioural tests of the agents on the `smoke` preset (issue 3, section 3). Each runs in
//! seconds on one libtorch thread; bit-for-bit checks rely on that fixed thread count.

use agents::config::{AgentConfig, Algo, Preset};
use agents::rng::TorchRng;
use agents::spec::{Action, ActionSpec, ImageSpec, Mode, ObsSpec, Observation, Transition};
use agents::world_model_agent::WorldModelAgent;
use agents::Agent;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tch::{Kind, Tensor};

fn setup() {
    tch::set_num_threads(1);
}

/// A 64×64 RGB frame of a road seen from the car: sky, grass, a grey road whose centre
/// shifts with the lateral offset and bends with the heading error, dashed centre line,
/// brightness from `light`. Stands in for simulator frames (this crate knows no renderer).
fn road_frame(offset: f32, heading: f32, light: f32, phase: usize) -> Vec<u8> {
    let mut img = vec![0u8; 64 * 64 * 3];
    for y in 0..64 {
        for x in 0..64 {
            let px = &mut img[(y * 64 + x) * 3..(y * 64 + x) * 3 + 3];
            let rgb = if y < 24 {
                [90.0, 140.0, 230.0 - y as f32 * 2.0]
            } else {
                let depth = (y - 23) as f32 / 40.0; // 0 at the horizon, 1 at the bottom
                let centre = 32.0 + (offset * 20.0 + heading * 30.0 * (1.0 - depth)) * depth;
                let half = 4.0 + 26.0 * depth;
                let dx = x as f32 - centre;
                if dx.abs() < 1.0 && ((y + phase) / 4).is_multiple_of(2) {
                    [240.0, 240.0, 240.0]
                } else if dx.abs() < half {
                    [100.0, 100.0, 105.0]
                } else if dx.abs() < half + 1.5 {
                    [230.0, 230.0, 230.0]
                } else {
                    [60.0, 130.0, 50.0]
                }
            };
            for c in 0..3 {
                px[c] = (rgb[c] * light).clamp(0.0, 255.0) as u8;
            }
        }
    }
    img
}

/// Episodes of a toy lane-keeping task: steering changes heading, heading moves the offset;
/// reward penalises the offset; leaving |offset| > 1 terminates.
fn road_episodes(n: usize, len: usize, seed: u64) -> Vec<Transition> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::new();
    for _ in 0..n {
        let (mut offset, mut heading) = (
            rng.random_range(-0.3..0.3f32),
            rng.random_range(-0.1..0.1f32),
        );
        let light = rng.random_range(0.7..1.2f32);
        let obs = |o, h, t| Observation {
            image: road_frame(o, h, light, t),
            state: vec![],
            is_first: t == 0,
        };
        out.push(Transition::first(obs(offset, heading, 0), 2));
        for t in 1..len {
            let action = [
                rng.random_range(-1.0..1.0f32),
                rng.random_range(-1.0..1.0f32),
            ];
            heading = (heading + 0.05 * action[1]).clamp(-0.5, 0.5);
            offset += 0.1 * heading;
            let terminated = offset.abs() > 1.0;
            out.push(Transition {
                obs: obs(offset, heading, t),
                action: Action(action.to_vec()),
                reward: 1.0 - offset * offset,
                terminated,
                truncated: !terminated && t + 1 == len,
            });
            if terminated {
                break;
            }
        }
    }
    out
}

/// The smoke preset in fp32 unless `overrides` say otherwise: `auto` would make these tests
/// bf16 on some machines and fp32 on others.
fn smoke(algo: Algo, overrides: &[&str]) -> AgentConfig {
    let mut sets = vec!["precision=fp32"];
    sets.extend_from_slice(overrides);
    AgentConfig::preset(algo, Preset::Smoke)
        .with_overrides(&sets)
        .unwrap()
}

/// Held by every test that trains in bf16. libtorch keeps autocast's cache of bf16 weight
/// copies for the whole process, not per thread, and a guard's drop clears it for every
/// thread: two bf16 agents training side by side in one process do not repeat their bits
/// (one agent per process, as `bench` runs them, does).
static BF16: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn bf16_alone() -> std::sync::MutexGuard<'static, ()> {
    BF16.lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn wm_agent(cfg: &AgentConfig) -> WorldModelAgent {
    let mut a =
        agents::factory::world_model_agent(cfg, &ObsSpec::default(), &ActionSpec::default())
            .unwrap();
    for t in road_episodes(3, 20, 1) {
        a.observe(&t).unwrap();
    }
    a
}

fn first_obs() -> Observation {
    Observation {
        image: road_frame(0.1, 0.0, 1.0, 0),
        state: vec![],
        is_first: true,
    }
}

/// The bits of every loss the update reports.
fn loss_bits(m: &agents::Metrics) -> Vec<u64> {
    m.values()
        .iter()
        .map(|v| v.map_or(u64::MAX, f64::to_bits))
        .collect()
}

#[test]
fn actor_gradients_reach_the_actor_and_never_the_world_model() {
    setup();
    let mut agent = wm_agent(&smoke(Algo::Lvm, &[]));
    let batch = agent.sample_batch().unwrap();
    let out = agent.model_step(&batch).unwrap();
    agent.learner.wm_opt.zero_grad();
    let before: Vec<Tensor> = agent
        .learner
        .wm
        .vs
        .trainable_variables()
        .iter()
        .map(|t| t.copy())
        .collect();
    agent.imagination_step(&out.posts).unwrap();
    let mut actor_grad = 0.0;
    for p in agent.learner.learner.actor_vs.trainable_variables() {
        let g = p.grad();
        assert!(g.defined(), "actor parameter without gradient");
        actor_grad += g.abs().sum(Kind::Float).double_value(&[]);
    }
    assert!(actor_grad > 0.0, "actor gradients are all zero");
    for (p, old) in agent
        .learner
        .wm
        .vs
        .trainable_variables()
        .iter()
        .zip(&before)
    {
        let g = p.grad();
        assert!(
            !g.defined() || g.abs().sum(Kind::Float).double_value(&[]) == 0.0,
            "world model got an actor gradient"
        );
        assert!(
            p.equal(old),
            "world-model weights changed during the actor step"
        );
        assert!(
            p.requires_grad(),
            "world model left frozen after imagination"
        );
    }
}

#[test]
fn k_rollouts_per_start_are_distinct() {
    setup();
    let cfg = smoke(Algo::Lvm, &["lvm.traj_num=4"]);
    let mut agent = wm_agent(&cfg);
    let batch = agent.sample_batch().unwrap();
    let out = agent.model_step(&batch).unwrap();
    let starts = out.posts.deter.size()[0];
    let mut rng = TorchRng::new(3);
    let roll = agent
        .learner
        .learner
        .imagine(&agent.learner.wm, &out.posts, &mut rng);
    let f = roll.feats.size()[2];
    let h = cfg.algorithm.world_model().unwrap().1.horizon;
    let feats = roll.feats.view([h + 1, starts, 4, f]);
    // Step 0: the 4 copies of each start are the same posterior state.
    let s0 = feats.get(0);
    assert!(s0.narrow(1, 1, 3).allclose(
        &s0.narrow(1, 0, 1).expand([starts, 3, f], false),
        0.0,
        0.0,
        false
    ));
    // Step 1 onwards: every pair of rollouts from a start differs (independent latent noise).
    for step in [1, h] {
        let s = feats.get(step);
        for i in 0..4 {
            for j in (i + 1)..4 {
                let diff =
                    (s.select(1, i) - s.select(1, j))
                        .abs()
                        .sum_dim_intlist(-1, false, Kind::Float);
                let min = diff.min().double_value(&[]);
                assert!(
                    min > 1e-4,
                    "rollouts {i} and {j} coincide at step {step} (min diff {min})"
                );
            }
        }
    }
}

/// Stated factor: the world-model loss on one fixed batch falls at least 3× within 100 updates.
/// Returns the first and last loss.
fn assert_fixed_batch_loss_falls_3x(agent: &mut WorldModelAgent) -> (f64, f64) {
    let batch = agent.sample_batch().unwrap();
    let first = agent.model_step(&batch).unwrap().loss.double_value(&[]);
    let mut last = first;
    for _ in 0..100 {
        last = agent.model_step(&batch).unwrap().loss.double_value(&[]);
    }
    assert!(last < first / 3.0, "loss {first} -> {last}: not a 3× drop");
    (first, last)
}

#[test]
fn world_model_loss_falls_on_per_frame_pixels() {
    setup();
    let cfg = smoke(
        Algo::Lvm,
        &["model.lr=0.002", "train.batch=8", "model.depth=8"],
    );
    assert_eq!(cfg.pixels, agents::pixels::PixelScaling::PerFrame);
    let mut agent = wm_agent(&cfg);
    assert_fixed_batch_loss_falls_3x(&mut agent);
}

#[test]
fn world_model_learns_road_frames() {
    setup();
    let cfg = smoke(
        Algo::Dreamer,
        &[
            "model.lr=0.002",
            "train.batch=8",
            "model.depth=8",
            "model.stoch=16",
            // The held-out margin below was measured on the fixed scaling; the per-frame one
            // (the smoke and cpu presets') has its own test above.
            "pixels=fixed",
        ],
    );
    let mut agent = wm_agent(&cfg);
    let (first, last) = assert_fixed_batch_loss_falls_3x(&mut agent);

    // Then fresh batches, so that the model generalises rather than memorises one batch.
    agent.train_model(150).unwrap();

    // A held-out frame (unseen offset, heading and light), filtered for 8 steps, then decoded.
    let _guard = tch::no_grad_guard();
    let frames: Vec<Vec<u8>> = (0..8).map(|t| road_frame(-0.45, 0.2, 0.9, t)).collect();
    let imgs = Tensor::from_slice(&frames.concat())
        .view([8, 64, 64, 3])
        .permute([0, 3, 1, 2]);
    let x = cfg.pixels.apply(&imgs);
    let embed = agent.learner.wm.embed(&x);
    let mut rng = TorchRng::new(9);
    let mut state = agents::rssm::LatentState::zeros(&agent.learner.wm.cfg, 1, tch::Device::Cpu);
    for t in 0..8 {
        state = agent.learner.wm.observe_step(
            &state,
            &Tensor::zeros([1, 2], (Kind::Float, tch::Device::Cpu)),
            &embed.narrow(0, t, 1),
            &mut rng,
        );
    }
    let recon = agent.learner.wm.decode(&state.feat());
    let target = x.narrow(0, 7, 1);
    let model_err = (&recon - &target)
        .square()
        .mean(Kind::Float)
        .double_value(&[]);
    let mean_frame = cfg
        .pixels
        .apply(
            &Tensor::from_slice(&batch_images(&mut agent))
                .view([-1, 64, 64, 3])
                .permute([0, 3, 1, 2]),
        )
        .mean_dim(0, true, Kind::Float);
    let mean_err = (mean_frame - &target)
        .square()
        .mean(Kind::Float)
        .double_value(&[]);
    eprintln!("loss {first:.1} -> {last:.1}; held-out frame MSE {model_err:.5} vs mean frame {mean_err:.5}");
    // Stated margin: at least 5% below the mean frame's error (measured: 0.0083 vs 0.0090).
    assert!(
        model_err < 0.95 * mean_err,
        "reconstruction error {model_err} vs mean-frame error {mean_err}"
    );
}

/// All training images of the agent's replay, HWC bytes.
fn batch_images(agent: &mut WorldModelAgent) -> Vec<u8> {
    agent
        .replay
        .episodes()
        .flat_map(|e| e.images.iter().copied())
        .collect()
}

fn act_sequence(agent: &mut dyn Agent, mode: Mode) -> Vec<Vec<u32>> {
    let mut out = Vec::new();
    for (t, tr) in road_episodes(1, 6, 42).into_iter().enumerate() {
        let obs = Observation {
            is_first: t == 0,
            ..tr.obs
        };
        out.push(
            agent
                .act(&obs, mode)
                .unwrap()
                .0
                .iter()
                .map(|x| x.to_bits())
                .collect(),
        );
    }
    out
}

fn save_load_round_trip(algo: Algo) {
    setup();
    let cfg = smoke(algo, &[]);
    let build = || {
        let mut a = agents::build(&cfg, &ObsSpec::default(), &ActionSpec::default()).unwrap();
        for t in road_episodes(3, 20, 1) {
            a.observe(&t).unwrap();
        }
        a
    };
    let mut a = build();
    a.train(3).unwrap();
    let dir = std::env::temp_dir().join(format!("agents-ckpt-{algo}-{}", std::process::id()));
    a.save(&dir).unwrap();
    let mut b = build(); // fresh weights, same replay contents
    b.load(&dir).unwrap();
    for mode in [Mode::Eval, Mode::Explore] {
        assert_eq!(
            act_sequence(a.as_mut(), mode),
            act_sequence(b.as_mut(), mode),
            "{algo}: actions differ after load ({mode:?})"
        );
    }
    let (ma, mb) = (a.train(1).unwrap(), b.train(1).unwrap());
    assert_eq!(
        loss_bits(&ma),
        loss_bits(&mb),
        "{algo}: next update differs after load: {ma:?} vs {mb:?}"
    );
    // A checkpoint from another config is refused.
    let other = smoke(algo, &["seed=99"]);
    let mut c = agents::build(&other, &ObsSpec::default(), &ActionSpec::default()).unwrap();
    assert!(c.load(&dir).is_err());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn save_load_gives_identical_actions_and_next_update_lvm() {
    save_load_round_trip(Algo::Lvm);
}

#[test]
fn save_load_gives_identical_actions_and_next_update_slac() {
    save_load_round_trip(Algo::Slac);
}

/// A checkpoint taken in the middle of an episode (a stop at an update boundary) holds the
/// acting filter state: after a load the episode goes on with the actions it would have
/// taken. Without that state the same steps act otherwise, so the test can fail.
fn mid_episode_round_trip(algo: Algo) {
    setup();
    let cfg = smoke(algo, &[]);
    let build = || {
        let mut a = agents::build(&cfg, &ObsSpec::default(), &ActionSpec::default()).unwrap();
        for t in road_episodes(3, 20, 1) {
            a.observe(&t).unwrap();
        }
        a
    };
    let steps = road_episodes(1, 10, 7);
    let obs = |t: usize| Observation {
        is_first: t == 0,
        ..steps[t].obs.clone()
    };
    let bits = |a: agents::Action| a.0.iter().map(|x| x.to_bits()).collect::<Vec<u32>>();
    let mut a = build();
    a.train(2).unwrap();
    for t in 0..5 {
        a.act(&obs(t), Mode::Explore).unwrap();
    }
    let dir = std::env::temp_dir().join(format!("agents-mid-{algo}-{}", std::process::id()));
    a.save(&dir).unwrap();
    let mut b = build();
    b.load(&dir).unwrap();
    let mut went_on = Vec::new();
    for t in 5..10 {
        let (x, y) = (
            a.act(&obs(t), Mode::Explore).unwrap(),
            b.act(&obs(t), Mode::Explore).unwrap(),
        );
        assert_eq!(
            bits(x.clone()),
            bits(y),
            "{algo}: step {t} differs after the load"
        );
        went_on.push(bits(x));
    }
    // SLAC cannot act on a continuing episode without its history at all.
    if algo != Algo::Slac {
        std::fs::remove_file(dir.join("acting.safetensors")).unwrap();
        let mut c = build();
        c.load(&dir).unwrap();
        let forgot: Vec<Vec<u32>> = (5..10)
            .map(|t| bits(c.act(&obs(t), Mode::Explore).unwrap()))
            .collect();
        assert_ne!(
            forgot, went_on,
            "{algo}: the acting state made no difference"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_mid_episode_checkpoint_goes_on_with_the_same_actions() {
    for algo in Algo::ALL {
        mid_episode_round_trip(algo);
    }
}

fn first_losses(algo: Algo, seed: u64, n: usize) -> Vec<Vec<u64>> {
    first_losses_with(algo, &[&format!("seed={seed}")], n)
}

fn first_losses_with(algo: Algo, overrides: &[&str], n: usize) -> Vec<Vec<u64>> {
    let cfg = smoke(algo, overrides);
    let mut a = agents::build(&cfg, &ObsSpec::default(), &ActionSpec::default()).unwrap();
    for t in road_episodes(3, 20, 1) {
        a.observe(&t).unwrap();
    }
    (0..n).map(|_| loss_bits(&a.train(1).unwrap())).collect()
}

#[test]
fn same_seed_same_first_20_updates_bit_for_bit() {
    setup();
    for algo in Algo::ALL {
        let (a, b) = (first_losses(algo, 7, 20), first_losses(algo, 7, 20));
        assert_eq!(a, b, "{algo}: same seed, different losses");
        assert_ne!(
            first_losses(algo, 8, 2),
            a[..2].to_vec(),
            "{algo}: the seed has no effect"
        );
    }
}

/// bf16 runs repeat themselves on one machine too (README, "Determinism"), and bf16 is not
/// fp32 under another name: autocast changes the losses.
#[test]
fn bf16_same_seed_same_first_10_updates_bit_for_bit() {
    setup();
    let _alone = bf16_alone();
    for algo in Algo::ALL {
        let bf16 = || first_losses_with(algo, &["seed=7", "precision=bf16"], 10);
        let a = bf16();
        assert_eq!(a, bf16(), "{algo}: same seed in bf16, different losses");
        assert_ne!(
            first_losses_with(algo, &["seed=7", "precision=fp32"], 2),
            a[..2].to_vec(),
            "{algo}: bf16 gives fp32's losses"
        );
    }
}

/// SLAC's latent model and SAC train under bf16 autocast as LVM's and Dreamer's updates do:
/// every loss stays finite and the latent model's falls.
#[test]
fn slac_trains_under_bf16() {
    setup();
    let _alone = bf16_alone();
    let cfg = smoke(Algo::Slac, &["precision=bf16", "slac.model_lr=0.001"]);
    let mut a = agents::build(&cfg, &ObsSpec::default(), &ActionSpec::default()).unwrap();
    for t in road_episodes(3, 20, 1) {
        a.observe(&t).unwrap();
    }
    let first = a.train(5).unwrap();
    a.train(60).unwrap();
    let last = a.train(5).unwrap();
    for m in [&first, &last] {
        for (name, v) in agents::Metrics::COLUMNS.iter().zip(m.values()) {
            assert!(v.is_none_or(f64::is_finite), "{name} = {v:?} under bf16");
        }
    }
    let (before, after) = (first.loss_model.unwrap(), last.loss_model.unwrap());
    assert!(
        after < before * 0.8,
        "SLAC's model loss under bf16 {before} -> {after}: not falling"
    );
}

#[test]
fn exploration_noise_only_when_exploring() {
    setup();
    // Two agents alike but for σ: exploring they act differently, evaluating identically (the
    // evaluation stream, seeded by the evaluation point, is the only randomness there).
    let mut quiet = wm_agent(&smoke(Algo::Lvm, &["lvm.expl_noise=0"]));
    let mut noisy = wm_agent(&smoke(Algo::Lvm, &["lvm.expl_noise=0.5"]));
    let obs = first_obs();
    let acts = |agent: &mut WorldModelAgent, mode: Mode| -> Vec<Action> {
        agent.begin_evaluation(100);
        (0..5).map(|_| agent.act(&obs, mode).unwrap()).collect()
    };
    assert_eq!(acts(&mut quiet, Mode::Eval), acts(&mut noisy, Mode::Eval));
    let (q, n) = (
        acts(&mut quiet, Mode::Explore),
        acts(&mut noisy, Mode::Explore),
    );
    assert_ne!(q, n, "σ = 0.5 adds no noise when exploring");
    // And an evaluation restarted at the same point repeats itself.
    assert_eq!(acts(&mut noisy, Mode::Eval), acts(&mut noisy, Mode::Eval));
    for a in q.iter().chain(&n) {
        assert!(
            a.0.iter().all(|x| (-1.0..=1.0).contains(x)),
            "action out of bounds: {a:?}"
        );
    }
}

#[test]
fn slac_alpha_adapts_and_targets_track_critics() {
    setup();
    let cfg = smoke(Algo::Slac, &[]);
    let mut a =
        agents::factory::slac_agent(&cfg, &ObsSpec::default(), &ActionSpec::default()).unwrap();
    for t in road_episodes(3, 20, 1) {
        a.observe(&t).unwrap();
    }
    let alpha0 = a.learner.alpha();
    let m = a.train(5).unwrap();
    assert_ne!(a.learner.alpha(), alpha0, "α did not move");
    assert!(
        m.loss_critic1.unwrap().is_finite()
            && m.loss_critic2.unwrap().is_finite()
            && m.entropy.is_some()
    );
    assert_eq!(m.value_mean, None, "SLAC has no λ-return value to report");

    // One more update: every target weight moves towards its critic by τ (Polyak averaging),
    // target' = target + τ (critic' − target), and no further.
    let (_, targets) = a.learner.critic_and_target_variables();
    let before: Vec<(String, Tensor)> = targets.into_iter().map(|(k, v)| (k, v.copy())).collect();
    a.train(1).unwrap();
    let (critics, targets) = a.learner.critic_and_target_variables();
    let tau = a.learner.tau();
    assert!(tau > 0.0 && tau < 1.0);
    for (name, old) in &before {
        let want = old + (&critics[name] - old) * tau;
        assert!(
            targets[name].allclose(&want, 1e-5, 1e-7, false),
            "{name}: target did not move by τ towards its critic"
        );
        assert!(!targets[name].equal(old), "{name}: target did not move");
        assert!(
            !targets[name].allclose(&critics[name], 1e-6, 1e-8, false),
            "{name}: target copied"
        );
    }
}

#[test]
fn spec_mismatch_is_an_error_not_a_panic() {
    setup();
    let mut agent = wm_agent(&smoke(Algo::Dreamer, &[]));
    let bad = Observation {
        image: vec![0; 10],
        state: vec![],
        is_first: true,
    };
    assert!(agent.act(&bad, Mode::Eval).is_err());
    let small = ObsSpec {
        image: ImageSpec {
            height: 32,
            width: 32,
            channels: 3,
        },
        state_dim: 0,
    };
    assert!(agents::factory::world_model_agent(
        &smoke(Algo::Dreamer, &[]),
        &small,
        &ActionSpec::default()
    )
    .is_err());
}

/// A sequence that crosses into a new episode (`is_first` at step k) forgets what came before:
/// its posterior states from k on do not depend on the steps before k.
#[test]
fn world_model_state_resets_where_an_episode_begins_inside_a_sequence() {
    setup();
    let agent = wm_agent(&smoke(Algo::Lvm, &[]));
    let (b, t, k) = (2i64, 6i64, 3i64);
    let opts = (Kind::Float, tch::Device::Cpu);
    let tail_images = Tensor::rand([b, t - k, 3, 64, 64], opts) - 0.5;
    let tail_actions = Tensor::rand([b, t - k, 2], opts) * 2.0 - 1.0;
    let batch = |head_seed: i64, is_first_at_k: bool| {
        tch::manual_seed(head_seed);
        let head_images = Tensor::rand([b, k, 3, 64, 64], opts) - 0.5;
        let head_actions = Tensor::rand([b, k, 2], opts) * 2.0 - 1.0;
        let is_first = Tensor::zeros([b, t], opts);
        if is_first_at_k {
            let _ = is_first.narrow(1, k, 1).fill_(1.0);
        }
        agents::rssm::WmBatch {
            images: Tensor::cat(&[head_images, tail_images.shallow_clone()], 1),
            states: Tensor::zeros([b, t, 0], opts),
            actions: Tensor::cat(&[head_actions, tail_actions.shallow_clone()], 1),
            rewards: Tensor::zeros([b, t], opts),
            terminals: Tensor::zeros([b, t], opts),
            is_first,
        }
    };
    // Posterior deterministic states [B, T, deter] (flattened batch-major in the output).
    let deters = |batch: &agents::rssm::WmBatch| {
        let out = agent.learner.wm.loss(batch, &mut TorchRng::new(5));
        out.posts.deter.view([b, t, -1])
    };
    let tail = |x: &Tensor| x.narrow(1, k, t - k);
    let (a, c) = (deters(&batch(1, true)), deters(&batch(2, true)));
    assert!(
        tail(&a).allclose(&tail(&c), 1e-6, 1e-6, false),
        "after the reset the states still depend on the previous episode"
    );
    // Without the mark the same two sequences differ after k: the test can tell.
    let (a, c) = (deters(&batch(1, false)), deters(&batch(2, false)));
    assert!(!tail(&a).allclose(&tail(&c), 1e-6, 1e-6, false));
}

/// A trained-a-little LVM agent (two critics), its imagined rollout from a batch's posterior
/// states, and the config.
fn lvm_rollout(
    overrides: &[&str],
) -> (
    WorldModelAgent,
    agents::imagination::Rollout,
    agents::rssm::LatentState,
) {
    let cfg = smoke(Algo::Lvm, overrides);
    let mut agent = wm_agent(&cfg);
    let batch = agent.sample_batch().unwrap();
    let posts = agent.model_step(&batch).unwrap().posts;
    let roll = agent
        .learner
        .learner
        .imagine(&agent.learner.wm, &posts, &mut TorchRng::new(11));
    (agent, roll, posts)
}

/// The λ-return of critic `i` with reward, discount and value all read at the states
/// `feats[from..from + H]`: `from = 1` is the convention (step t's reward, discount and value
/// belong to s_{t+1}); `from = 0` is the off-by-one the test must tell apart.
fn return_read_at(
    agent: &WorldModelAgent,
    roll: &agents::imagination::Rollout,
    i: usize,
    from: i64,
) -> Tensor {
    let l = &agent.learner.learner;
    let (h, n, f) = (l.cfg.horizon, roll.feats.size()[1], roll.feats.size()[2]);
    let states = roll.feats.narrow(0, from, h).reshape([h * n, f]);
    let wm = &agent.learner.wm;
    let reward = wm.reward(&states).view([h, n]);
    let discount = wm.discount(&states, l.cfg.gamma).view([h, n]);
    let v = l.value(i, &states).view([h, n]);
    agents::returns::lambda_return(&reward, &v, &discount, &v.get(h - 1), l.cfg.lambda)
}

#[test]
fn actor_loss_reads_reward_discount_and_value_of_step_t_at_the_next_state() {
    setup();
    let (agent, roll, _) = lvm_rollout(&[]);
    let _guard = tch::no_grad_guard();
    let (_, target, weights) = agent.learner.learner.actor_loss(&agent.learner.wm, &roll);
    let aligned = return_read_at(&agent, &roll, 0, 1).minimum(&return_read_at(&agent, &roll, 1, 1));
    let shifted_back =
        return_read_at(&agent, &roll, 0, 0).minimum(&return_read_at(&agent, &roll, 1, 0));
    assert!(
        target.allclose(&aligned, 1e-5, 1e-5, false),
        "target != λ-return at s_t+1"
    );
    assert!(
        !target.allclose(&shifted_back, 1e-3, 1e-3, false),
        "the test cannot tell s_t from s_t+1"
    );
    // Weights: Π_{k<t} d_k with d_k the discount predicted at s_{k+1}; 1 at t = 0.
    let l = &agent.learner.learner;
    let (h, n, f) = (l.cfg.horizon, roll.feats.size()[1], roll.feats.size()[2]);
    let d = agent
        .learner
        .wm
        .discount(&roll.feats.narrow(0, 1, h).reshape([h * n, f]), l.cfg.gamma)
        .view([h, n]);
    for t in 0..h {
        let want = if t == 0 {
            Tensor::ones([n], (Kind::Float, tch::Device::Cpu))
        } else {
            d.narrow(0, 0, t).prod_dim_int(0, false, Kind::Float)
        };
        assert!(
            weights.get(t).allclose(&want, 1e-5, 1e-6, false),
            "weight of step {t}"
        );
    }
}

#[test]
fn the_actor_maximises_the_min_of_the_two_critics_returns() {
    setup();
    let (agent, roll, _) = lvm_rollout(&[]);
    let _guard = tch::no_grad_guard();
    let l = &agent.learner.learner;
    assert_eq!(
        l.cfg.actor.preact_penalty, 0.0,
        "smoke LVM has no extra actor term"
    );
    let (loss, _, weights) = l.actor_loss(&agent.learner.wm, &roll);
    let (r1, r2) = (
        return_read_at(&agent, &roll, 0, 1),
        return_read_at(&agent, &roll, 1, 1),
    );
    let of = |target: &Tensor| -(&weights * target).mean(Kind::Float).double_value(&[]);
    let got = loss.double_value(&[]);
    assert!(
        (got - of(&r1.minimum(&r2))).abs() < 1e-5,
        "loss is not −E[w · min(R1, R2)]"
    );
    // Not a coincidence: the critics disagree, so each single return gives another loss.
    for (name, r) in [
        ("critic 1", &r1),
        ("critic 2", &r2),
        ("max", &r1.maximum(&r2)),
    ] {
        assert!((got - of(r)).abs() > 1e-6, "the loss also equals {name}'s");
    }
}

#[test]
fn both_critics_get_gradients_and_both_change() {
    setup();
    let (mut agent, _, posts) = lvm_rollout(&[]);
    let before: Vec<(String, Tensor)> = agent
        .learner
        .learner
        .critic_vs
        .variables()
        .into_iter()
        .map(|(k, v)| (k, v.copy()))
        .collect();
    agent.imagination_step(&posts).unwrap();
    let after = agent.learner.learner.critic_vs.variables();
    for critic in ["critic0", "critic1"] {
        let mut n = 0;
        for (name, old) in before.iter().filter(|(k, _)| k.starts_with(critic)) {
            let g = after[name].grad();
            assert!(
                g.defined() && g.abs().sum(Kind::Float).double_value(&[]) > 0.0,
                "{name}: no gradient"
            );
            assert!(!after[name].equal(old), "{name} did not change");
            n += 1;
        }
        assert!(n > 0, "no variables named {critic}*");
    }
}

#[test]
fn the_continuation_head_sets_the_discount_and_cuts_the_return() {
    setup();
    // Without the head the discount is γ everywhere.
    let (agent, roll, _) = lvm_rollout(&["model.use_cont=false"]);
    let l = &agent.learner.learner;
    let (h, n, f) = (l.cfg.horizon, roll.feats.size()[1], roll.feats.size()[2]);
    let next = roll.feats.narrow(0, 1, h).reshape([h * n, f]).detach();
    let d = agent.learner.wm.discount(&next, l.cfg.gamma);
    assert!(d.allclose(&d.full_like(l.cfg.gamma), 0.0, 1e-7, false));

    // With it, the discount is γ·σ(head) and follows the head: a head that says "ended"
    // everywhere (output −20) makes the target the one-step reward.
    let (agent, roll, _) = lvm_rollout(&["model.use_cont=true"]);
    let l = &agent.learner.learner;
    let next = roll.feats.narrow(0, 1, h).reshape([h * n, f]).detach();
    let gamma = l.cfg.gamma;
    let d = agent.learner.wm.discount(&next, gamma);
    let (lo, hi) = (d.min().double_value(&[]), d.max().double_value(&[]));
    assert!(
        lo > 0.0 && hi < gamma && hi > lo,
        "discount {lo}..{hi} is not γ·σ(head)"
    );
    tch::no_grad(|| {
        for (name, mut v) in agent.learner.wm.vs.variables() {
            if name.starts_with("cont") {
                let fill = if name.ends_with("bias") { -20.0 } else { 0.0 };
                let _ = v.fill_(fill);
            }
        }
    });
    let d = agent.learner.wm.discount(&next, gamma);
    assert!(
        d.max().double_value(&[]) < 1e-6,
        "a head saying 'ended' still discounts by γ"
    );
    let _guard = tch::no_grad_guard();
    let (_, target, weights) = l.actor_loss(&agent.learner.wm, &roll);
    let reward = agent.learner.wm.reward(&next).view([h, n]);
    assert!(
        target.allclose(&reward, 1e-4, 1e-4, false),
        "ended ⇒ R_t = r_t"
    );
    assert!(weights.narrow(0, 1, h - 1).abs().max().double_value(&[]) < 1e-6);
}

/// The actor's gradient after `loss` of a rollout, parameter by parameter.
fn actor_grads(agent: &WorldModelAgent, roll: &agents::imagination::Rollout) -> Vec<Tensor> {
    let l = &agent.learner.learner;
    for (_, mut v) in l.actor_vs.variables() {
        v.zero_grad();
    }
    let (loss, _, _) = l.actor_loss(&agent.learner.wm, roll);
    loss.backward();
    let mut vars: Vec<(String, Tensor)> = l.actor_vs.variables().into_iter().collect();
    vars.sort_by(|a, b| a.0.cmp(&b.0));
    vars.iter().map(|(_, v)| v.grad().copy()).collect()
}

#[test]
fn the_actors_gradient_arrives_only_through_its_actions() {
    setup();
    for algo in [Algo::Lvm, Algo::Dreamer] {
        let mut agent = wm_agent(&smoke(algo, &[]));
        let batch = agent.sample_batch().unwrap();
        let posts = agent.model_step(&batch).unwrap().posts;
        let l = &agent.learner.learner;
        let wm = &agent.learner.wm;
        let learners = l.imagine(wm, &posts, &mut TorchRng::new(21));
        // The same rollout, the actor fed constants: the states as plain numbers, so any
        // gradient can only come back through the actions into the model.
        let mut rng = TorchRng::new(21);
        let mut state = posts.detach().repeat_each(l.cfg.traj_num);
        let mut feats = vec![state.feat()];
        for _ in 0..l.cfg.horizon {
            let input = feats.last().unwrap().detach();
            let policy = l.actor.imagine(&input, &mut rng);
            state = wm.imagine_step(&state, &policy.action, &mut rng);
            feats.push(state.feat());
        }
        let constants = agents::imagination::Rollout {
            feats: Tensor::stack(&feats, 0),
            entropy: None,
            preact_sq: None,
        };
        assert!(learners.feats.allclose(&constants.feats, 1e-6, 1e-6, false));
        let (g1, g2) = (
            actor_grads(&agent, &learners),
            actor_grads(&agent, &constants),
        );
        let mut total = 0.0;
        for (a, b) in g1.iter().zip(&g2) {
            assert!(
                a.allclose(b, 1e-5, 1e-7, false),
                "{algo}: the actor's input carries gradient"
            );
            total += a.abs().sum(Kind::Float).double_value(&[]);
        }
        assert!(total > 0.0, "{algo}: no actor gradient at all");
    }
}

#[test]
fn the_actor_step_alone_moves_the_actor_and_leaves_the_critics_and_model_as_they_were() {
    setup();
    let mut agent = wm_agent(&smoke(Algo::Lvm, &[]));
    let batch = agent.sample_batch().unwrap();
    let posts = agent.model_step(&batch).unwrap().posts.detach();
    let snapshot = |vs: &tch::nn::VarStore| -> Vec<Tensor> {
        let mut vars: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        vars.iter().map(|(_, v)| v.copy()).collect()
    };
    let inner = &mut agent.learner;
    let (learner, wm) = (&mut inner.learner, &mut inner.wm);
    let before = (
        snapshot(&learner.actor_vs),
        snapshot(&learner.critic_vs),
        snapshot(&wm.vs),
    );
    learner
        .actor_update(wm, &posts, &mut TorchRng::new(3))
        .unwrap();
    let after = (
        snapshot(&learner.actor_vs),
        snapshot(&learner.critic_vs),
        snapshot(&wm.vs),
    );
    let same = |a: &[Tensor], b: &[Tensor]| a.iter().zip(b).all(|(x, y)| x.equal(y));
    assert!(!same(&before.0, &after.0), "the actor did not move");
    assert!(same(&before.1, &after.1), "a critic moved");
    assert!(same(&before.2, &after.2), "the world model moved");
}

#[test]
fn without_the_stop_gradient_the_actors_input_carries_gradient_too() {
    setup();
    for algo in [Algo::Lvm, Algo::Dreamer] {
        let off = format!("{algo}.actor.stop_gradient_input=false");
        let grads = |overrides: &[&str]| {
            let mut agent = wm_agent(&smoke(algo, overrides));
            let batch = agent.sample_batch().unwrap();
            let posts = agent.model_step(&batch).unwrap().posts;
            let l = &agent.learner.learner;
            let roll = l.imagine(&agent.learner.wm, &posts, &mut TorchRng::new(21));
            (roll.feats.detach(), actor_grads(&agent, &roll))
        };
        let ((feats_on, on), (feats_off, without)) = (grads(&[]), grads(&[off.as_str()]));
        // The flag changes no forward value: the same rollout, but other gradients.
        assert!(feats_on.equal(&feats_off), "{algo}: other rollouts");
        let differs = on
            .iter()
            .zip(&without)
            .any(|(a, b)| !a.allclose(b, 1e-5, 1e-7, false));
        assert!(differs, "{algo}: the flag changed nothing");
    }
}

/// An evaluation's episodes act side by side (`act_batch`): each row's actions follow from
/// that row's own observations (changing another row's frames changes nothing in it), and a
/// row matches, to float rounding, the same episode acted on alone where the agent draws
/// nothing in evaluation (SLAC's mean action; the deterministic LVM actor aside from its
/// posterior sample, whose draws the batch takes for all rows at once).
#[test]
fn act_batch_keeps_each_episode_to_its_own_observations() {
    setup();
    let frame = |t: usize, offset: f32| Observation {
        image: road_frame(offset, 0.05, 1.0, t),
        state: vec![],
        is_first: t == 0,
    };
    for algo in Algo::ALL {
        let cfg = smoke(algo, &[]);
        let build = || agents::build(&cfg, &ObsSpec::default(), &ActionSpec::default()).unwrap();
        let run = |offsets: &[f32]| {
            let mut a = build();
            a.begin_evaluation(5);
            (0..6)
                .map(|t| {
                    let obs: Vec<_> = offsets.iter().map(|&o| frame(t, o)).collect();
                    a.act_batch(&obs, Mode::Eval).unwrap()
                })
                .collect::<Vec<_>>()
        };
        let (base, other) = (run(&[0.1, -0.2, 0.3]), run(&[0.1, 0.6, -0.5]));
        for (t, (b, o)) in base.iter().zip(&other).enumerate() {
            assert_eq!(b.len(), 3, "{algo}: one action per observation");
            assert_eq!(
                b[0], o[0],
                "{algo}: step {t}: row 0 moved with rows 1 and 2"
            );
        }
        // Discrete latents (DreamerV3's) may map two frames to one state at a step; over the
        // episode, row 1 must follow its own frames.
        assert!(
            base.iter().zip(&other).any(|(b, o)| b[1] != o[1]),
            "{algo}: row 1 ignores its own frames"
        );
        if algo == Algo::Slac {
            let mut alone = build();
            alone.begin_evaluation(5);
            for (t, b) in base.iter().enumerate() {
                let a = alone.act(&frame(t, -0.2), Mode::Eval).unwrap();
                for (x, y) in a.0.iter().zip(&b[1].0) {
                    assert!(
                        (x - y).abs() < 1e-4,
                        "slac: step {t}: alone {a:?}, in a batch {:?}",
                        b[1]
                    );
                }
            }
        }
    }
}
