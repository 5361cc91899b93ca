//! The training-throughput workload of `bench perf train`, matching
//! `shared/baselines/torch_world_model.py`: a Dreamer v1 world model (conv depth 32, GRU 200,
//! stoch 30, action 2) updated on a random B×T batch, and an imagination update of horizon H
//! from every posterior state, fp32. Both go through this crate's real training code. Or an
//! algorithm's own networks from a preset, SLAC's included (its model step and SAC step through
//! the agent). Every update is timed part by part through [`crate::part_clock`].

use crate::actor::{ActorConfig, ActorKind};
use crate::imagination::{ImaginationConfig, ImaginationLearner};
use crate::nets::Activation;
use crate::optim::Adam;
use crate::part_clock::{Part, Recording};
use crate::rng::TorchRng;
use crate::rssm::{RssmConfig, WmBatch, WorldModel};
use crate::spec::{Action, ObsSpec, Observation, Transition};
use crate::{Agent, AgentConfig, Result};
use std::time::Instant;
use tch::{Device, Kind, Tensor};

#[derive(Clone, Debug)]
pub struct PerfSetup {
    pub batch: i64,
    pub seq_len: i64,
    pub horizon: i64,
    pub reps: usize,
    pub warmup: usize,
    pub threads: i32,
    pub device: Device,
    pub precision: crate::precision::Precision,
    /// The networks: [`baseline_model`] and [`baseline_imagination`] for the comparison with
    /// the PyTorch script, or an algorithm's preset (e.g. LVM's paper sizes, K = 4).
    pub model: RssmConfig,
    pub imagination: ImaginationConfig,
    /// Images as a job's replay gives them: HWC frames viewed as [B, T, C, H, W], so stored
    /// channels-last, where the PyTorch script feeds contiguous NCHW. The layout decides which
    /// kernels oneDNN picks, so an algorithm's workload, which stands for a job, uses it.
    pub camera_layout: bool,
}

/// One part of an update: its mean seconds per update and its counted FLOPs.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PartFigures {
    pub name: &'static str,
    pub seconds: f64,
    pub flops: f64,
}

/// One update's figures: `world model`, `imagination`, `SLAC model` or `SAC`.
#[derive(Clone, Debug, serde::Serialize)]
pub struct UpdateFigures {
    pub name: &'static str,
    /// Median seconds of one update (SLAC's two halves: the mean of their parts' sum, as one
    /// call runs both).
    pub seconds: f64,
    /// Counted conv + matmul FLOPs per update, forward and backward: the parts' sum.
    pub flops: f64,
    /// Where the time goes, in the order the update runs; `other` is what no part marked.
    pub parts: Vec<PartFigures>,
}

impl UpdateFigures {
    pub fn gflops_per_s(&self) -> f64 {
        self.flops / self.seconds / 1e9
    }
}

#[derive(Clone, Debug)]
pub struct PerfResult {
    /// World model then imagination, or SLAC's model then SAC.
    pub updates: Vec<UpdateFigures>,
    /// Median seconds of the actor's half of an imagination update alone: imagination, reward
    /// and continuation heads, λ-returns of every critic, backward through the frozen model,
    /// actor step. The PyTorch script's imagination step does this work less the heads and
    /// the λ-returns. None for SLAC.
    pub imag_actor_update_s: Option<f64>,
    /// Median seconds of one whole call when it runs several updates (SLAC's model and SAC).
    pub whole_update_s: Option<f64>,
    /// Model loss at the first and last sanity update on the fixed batch.
    pub sanity_loss: (f64, f64),
    /// Peak resident memory of the process so far (VmHWM), MiB; None where unavailable.
    pub peak_rss_mib: Option<f64>,
}

impl PerfResult {
    pub fn update(&self, name: &str) -> Option<&UpdateFigures> {
        self.updates.iter().find(|u| u.name == name)
    }
}

/// The baseline script's model: Dreamer v1 sizes, dense layers of 200 (reward: 2 hidden).
pub fn baseline_model() -> RssmConfig {
    RssmConfig {
        dense_units: 200,
        dense_act: Activation::Relu,
        use_cont: false,
        ..crate::algos::dreamer::model()
    }
}

/// The baseline's actor and value: 2 × 256 ReLU, tanh actor, one value net, K = 1.
pub fn baseline_imagination(horizon: i64) -> ImaginationConfig {
    let d = crate::algos::dreamer::imagination();
    ImaginationConfig {
        traj_num: 1,
        horizon,
        n_critics: 1,
        actor: ActorConfig {
            kind: ActorKind::Deterministic,
            units: 256,
            layers: 2,
            act: Activation::Relu,
            ..d.actor
        },
        critic_units: 256,
        critic_layers: 2,
        critic_act: Activation::Relu,
        ..d
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// One timed call's clock: median wall seconds, and the parts' mean seconds per call (their
/// sum is the mean call: the last part, `other`, runs to the call's end).
struct Timed {
    median_s: f64,
    parts: Vec<Part>,
}

/// Times `reps` calls of `f` after `warmup` untimed ones, with the part clock on.
fn time_parts(
    reps: usize,
    warmup: usize,
    device: Device,
    group: &'static str,
    mut f: impl FnMut(),
) -> Timed {
    for _ in 0..warmup {
        f();
    }
    let reps = reps.max(1);
    let clock = Recording::start(device, group);
    let seconds: Vec<f64> = (0..reps)
        .map(|_| {
            clock.restart(group);
            let t0 = Instant::now();
            f();
            crate::part_clock::lap("other");
            t0.elapsed().as_secs_f64()
        })
        .collect();
    let parts = clock
        .parts()
        .into_iter()
        .map(|p| Part {
            seconds: p.seconds / reps as f64,
            ..p
        })
        .collect();
    Timed {
        median_s: median(seconds),
        parts,
    }
}

/// The parts of `group` with their counted FLOPs (a timed part nobody counted has none).
fn figures(
    name: &'static str,
    seconds: f64,
    timed: &[Part],
    flops: &[(&'static str, f64)],
) -> UpdateFigures {
    let mut parts: Vec<PartFigures> = timed
        .iter()
        .filter(|p| p.group == name)
        .map(|p| PartFigures {
            name: p.name,
            seconds: p.seconds,
            flops: flops
                .iter()
                .filter(|f| f.0 == p.name)
                .fold(0.0, |sum, f| sum + f.1),
        })
        .collect();
    for (n, f) in flops {
        if !parts.iter().any(|p| p.name == *n) {
            parts.push(PartFigures {
                name: n,
                seconds: 0.0,
                flops: *f,
            });
        }
    }
    UpdateFigures {
        name,
        seconds,
        flops: flops.iter().fold(0.0, |sum, f| sum + f.1),
        parts,
    }
}

/// VmHWM from /proc/self/status, in MiB.
pub fn peak_rss_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

/// A random B×T batch as the workload's: images centred like real preprocessed pixels.
fn random_batch(s: &PerfSetup, rng: &mut TorchRng) -> WmBatch {
    let (b, t) = (s.batch, s.seq_len);
    let opts = (Kind::Float, s.device);
    rng.with_seeded(|| WmBatch {
        // The baseline feeds rand() in [0, 1); ours are centred like real preprocessed pixels.
        images: if s.camera_layout {
            (Tensor::rand([b, t, 64, 64, 3], opts) - 0.5).permute([0, 1, 4, 2, 3])
        } else {
            Tensor::rand([b, t, 3, 64, 64], opts) - 0.5
        },
        states: Tensor::zeros([b, t, 0], opts),
        actions: Tensor::rand([b, t, 2], opts) * 2.0 - 1.0,
        rewards: Tensor::randn([b, t], opts),
        terminals: Tensor::zeros([b, t], opts),
        is_first: Tensor::zeros([b, t], opts),
    })
}

/// Times LVM's or Dreamer's two updates (`world model`, `imagination`) on a random batch.
pub fn run(s: &PerfSetup, sanity_updates: usize) -> PerfResult {
    crate::roofline::set_threads(s.threads);
    let mut rng = TorchRng::new(0);
    let model_cfg = s.model.clone();
    let mut wm = WorldModel::new(
        &model_cfg,
        &crate::spec::ObsSpec::default(),
        2,
        s.device,
        &mut rng,
    );
    let mut wm_opt = Adam::new(
        &wm.vs,
        model_cfg.lr,
        model_cfg.adam_eps,
        Some(model_cfg.grad_clip),
    );
    let mut learner =
        ImaginationLearner::new(&s.imagination, model_cfg.feat_dim(), 2, s.device, &mut rng);
    let (b, t) = (s.batch, s.seq_len);
    let batch = random_batch(s, &mut rng);
    let (precision, device) = (s.precision, s.device);
    let mut wm_step = |wm: &mut WorldModel, rng: &mut TorchRng| {
        let _precision = crate::precision::AutocastGuard::new(precision, device);
        let out = wm.loss(&batch, rng);
        wm_opt
            .backward_step(&out.loss)
            .expect("finite losses on synthetic data");
        out
    };
    let first = wm_step(&mut wm, &mut rng).loss.double_value(&[]);
    let mut last = first;
    for _ in 1..sanity_updates {
        last = wm_step(&mut wm, &mut rng).loss.double_value(&[]);
    }
    let wm_timed = time_parts(s.reps, s.warmup, device, "world model", || {
        wm_step(&mut wm, &mut rng);
    });
    let starts = wm_step(&mut wm, &mut rng).posts;
    let imag_timed = time_parts(s.reps, s.warmup, device, "imagination", || {
        let _precision = crate::precision::AutocastGuard::new(precision, device);
        learner
            .update(&mut wm, &starts, &mut rng, &Default::default())
            .expect("finite losses on synthetic data");
    });
    let actor_timed = time_parts(s.reps, s.warmup, device, "actor alone", || {
        let _precision = crate::precision::AutocastGuard::new(precision, device);
        learner
            .actor_update(&mut wm, &starts, &mut rng)
            .expect("finite losses on synthetic data");
    });
    let mut wm_flops = wm.loss_flops_by_part(b, t);
    let wm_forward: f64 = wm_flops.iter().map(|p| p.1).sum();
    wm_flops.push(("backward", 2.0 * wm_forward));
    PerfResult {
        updates: vec![
            figures("world model", wm_timed.median_s, &wm_timed.parts, &wm_flops),
            figures(
                "imagination",
                imag_timed.median_s,
                &imag_timed.parts,
                &learner.update_flops_by_part(&wm, b * t),
            ),
        ],
        imag_actor_update_s: Some(actor_timed.median_s),
        whole_update_s: None,
        sanity_loss: (first, last),
        peak_rss_mib: peak_rss_mib(),
    }
}

/// Random camera episodes for SLAC's replay: `n` episodes of `len` steps.
fn random_episodes(n: usize, len: usize, rng: &mut TorchRng) -> Vec<Transition> {
    let pixels = ObsSpec::default().image.len() as i64;
    let mut out = Vec::new();
    for _ in 0..n {
        for t in 0..len {
            let (image, action) = rng.with_seeded(|| {
                let image = Tensor::randint(256, [pixels], (Kind::Uint8, Device::Cpu));
                let action = Tensor::rand([2], (Kind::Float, Device::Cpu)) * 2.0 - 1.0;
                (
                    Vec::<u8>::try_from(&image).expect("u8 pixels"),
                    Vec::<f32>::try_from(&action).expect("f32 actions"),
                )
            });
            let obs = Observation {
                image,
                state: vec![],
                is_first: t == 0,
            };
            out.push(if t == 0 {
                Transition::first(obs, 2)
            } else {
                Transition {
                    obs,
                    action: Action(action),
                    reward: (t % 7) as f32 / 7.0,
                    terminated: false,
                    truncated: t + 1 == len,
                }
            });
        }
    }
    out
}

/// Times SLAC's update (its latent model's step, then SAC's) through the agent itself, on a
/// replay of random camera episodes, with the batch sizes of `cfg` (B, T, H are its own).
pub fn run_slac(cfg: &AgentConfig, s: &PerfSetup, sanity_updates: usize) -> Result<PerfResult> {
    crate::roofline::set_threads(s.threads);
    let mut agent = crate::factory::slac_agent(
        cfg,
        &ObsSpec::default(),
        &crate::spec::ActionSpec::default(),
    )?;
    let mut rng = TorchRng::new(0);
    for t in random_episodes(4, 200, &mut rng) {
        agent.observe(&t)?;
    }
    let loss = |m: crate::Metrics| m.loss_model.unwrap_or(f64::NAN);
    let first = loss(agent.train_model(1)?);
    let mut last = first;
    for _ in 1..sanity_updates {
        last = loss(agent.train_model(1)?);
    }
    let mut failed = None;
    let timed = time_parts(s.reps, s.warmup, s.device, "SLAC model", || {
        if let Err(e) = agent.train(1) {
            failed.get_or_insert(e);
        }
    });
    if let Some(e) = failed {
        return Err(e);
    }
    let (model_flops, sac_flops) = agent.learner.update_flops_by_part();
    let half = |name, flops: &[(&'static str, f64)]| {
        let seconds = timed
            .parts
            .iter()
            .filter(|p| p.group == name)
            .map(|p| p.seconds)
            .sum();
        figures(name, seconds, &timed.parts, flops)
    };
    Ok(PerfResult {
        updates: vec![half("SLAC model", &model_flops), half("SAC", &sac_flops)],
        imag_actor_update_s: None,
        whole_update_s: Some(timed.median_s),
        sanity_loss: (first, last),
        peak_rss_mib: peak_rss_mib(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Algo, AlgoConfig, Preset};
    use crate::roofline::{conv_flops, matmul_flops};

    fn smoke(algo: Algo) -> AgentConfig {
        AgentConfig::preset(algo, Preset::Smoke)
    }

    fn setup(cfg: &AgentConfig) -> PerfSetup {
        let (model, imagination) = cfg
            .algorithm
            .world_model()
            .map(|(m, i)| (m.clone(), i.clone()))
            .unwrap_or_else(|| (baseline_model(), baseline_imagination(3)));
        PerfSetup {
            batch: 2,
            seq_len: 3,
            horizon: imagination.horizon,
            reps: 2,
            warmup: 0,
            threads: 1,
            device: Device::Cpu,
            precision: Default::default(),
            model,
            imagination,
            camera_layout: true,
        }
    }

    fn part_names(u: &UpdateFigures) -> Vec<&'static str> {
        u.parts.iter().map(|p| p.name).collect()
    }

    #[test]
    fn every_update_is_split_into_its_parts() {
        let r = run(&setup(&smoke(Algo::Lvm)), 1);
        let wm = r.update("world model").unwrap();
        assert_eq!(
            part_names(wm),
            [
                "encoder",
                "RSSM steps",
                "decoder",
                "losses",
                "heads",
                "backward",
                "optimiser",
                "other"
            ]
        );
        let imag = r.update("imagination").unwrap();
        for part in [
            "rollout",
            "returns",
            "actor backward",
            "critics",
            "optimiser",
        ] {
            assert!(part_names(imag).contains(&part), "{part}: {imag:?}");
        }
        let cfg = smoke(Algo::Slac);
        let r = run_slac(&cfg, &setup(&cfg), 2).unwrap();
        let names = |n| part_names(r.update(n).unwrap());
        assert_eq!(
            names("SLAC model"),
            [
                "batch",
                "encoder",
                "latent steps",
                "decoder",
                "losses",
                "heads",
                "backward",
                "optimiser"
            ]
        );
        for part in [
            "batch",
            "latents",
            "target",
            "critics",
            "actor",
            "backward",
            "optimiser",
        ] {
            assert!(names("SAC").contains(&part), "{part}: {:?}", names("SAC"));
        }
        for u in &r.updates {
            assert!(u.seconds > 0.0 && u.flops > 0.0, "{u:?}");
        }
    }

    /// The clock reads the time and nothing else: an update timed part by part leaves the
    /// same weights, to the bit, as one untimed.
    #[test]
    fn timing_the_parts_changes_no_bit() {
        let s = setup(&smoke(Algo::Lvm));
        let weights = |timed: bool| {
            let mut rng = TorchRng::new(3);
            let wm = WorldModel::new(&s.model, &ObsSpec::default(), 2, Device::Cpu, &mut rng);
            let mut opt = Adam::new(&wm.vs, 1e-3, 1e-8, Some(100.0));
            let batch = random_batch(&s, &mut rng);
            let _clock = timed.then(|| Recording::start(Device::Cpu, "world model"));
            for _ in 0..2 {
                let out = wm.loss(&batch, &mut rng);
                opt.backward_step(&out.loss).unwrap();
            }
            let mut v: Vec<(String, Tensor)> = wm.vs.variables().into_iter().collect();
            v.sort_by(|a, b| a.0.cmp(&b.0));
            v
        };
        for ((name, a), (_, b)) in weights(false).iter().zip(weights(true)) {
            assert!(a.equal(&b), "{name} differs once timed");
        }
    }

    #[test]
    fn slac_counts_agree_with_a_hand_count() {
        let cfg = smoke(Algo::Slac);
        let AlgoConfig::Slac(s) = &cfg.algorithm else {
            unreachable!()
        };
        let c = &s.slac;
        let agent =
            crate::factory::slac_agent(&cfg, &ObsSpec::default(), &Default::default()).unwrap();
        let (model, sac) = agent.learner.update_flops_by_part();
        let get = |parts: &[(&str, f64)], n: &str| parts.iter().find(|p| p.0 == n).unwrap().1;
        let (l, a) = (c.seq_len as i64, 2);
        // Encoder of depth d: 64 -> 31 -> 14 -> 6 -> 2 pixels a side, then the dense layer.
        let d = c.depth;
        let enc = conv_flops(1, 3, d, (4, 4), (31, 31))
            + conv_flops(1, d, 2 * d, (4, 4), (14, 14))
            + conv_flops(1, 2 * d, 4 * d, (4, 4), (6, 6))
            + conv_flops(1, 4 * d, 8 * d, (4, 4), (2, 2))
            + matmul_flops(1, 32 * d, c.feature_dim);
        let rows = c.model_batch as i64 * l;
        assert_eq!(get(&model, "encoder"), rows as f64 * enc);
        // Reward net: [z_{t-1}, a_t, z_t] -> hidden -> hidden -> (mean, std), per transition.
        let z = c.z1 + c.z2;
        let reward = matmul_flops(1, 2 * z + a, c.hidden)
            + matmul_flops(1, c.hidden, c.hidden)
            + matmul_flops(1, c.hidden, 2);
        let transitions = (c.model_batch as i64 * (l - 1)) as f64;
        assert_eq!(get(&model, "heads"), transitions * reward);
        // Both critics on [z, a] -> units × layers -> 1, per SAC sample.
        let mut q = matmul_flops(1, z + a, c.sac_units) + matmul_flops(1, c.sac_units, 1);
        q += (c.sac_layers as f64 - 1.0) * matmul_flops(1, c.sac_units, c.sac_units);
        assert_eq!(get(&sac, "critics"), c.sac_batch as f64 * 2.0 * q);
    }
}
