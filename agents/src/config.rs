//! Resolved agent configuration: algorithm, preset, dotted overrides.
//!
//! A config is built from a preset (`paper`, `cpu`, `smoke`) for one algorithm, then
//! `--set key=value` overrides are applied through its TOML form: the key must already exist
//! (a typo is an error, never a new setting) and the value must have the key's type.

use crate::device::DeviceChoice;
use crate::error::{AgentError, Result};
use crate::imagination::ImaginationConfig;
use crate::pixels::PixelScaling;
use crate::rssm::RssmConfig;
use crate::slac::SlacConfig;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Algo {
    Lvm,
    Dreamer,
    Slac,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// The paper's sizes (LVM's table; Dreamer v1's and SLAC's own defaults for theirs).
    Paper,
    /// Small enough to train on a 2-core CPU.
    Cpu,
    /// Tiny: seconds, for tests.
    Smoke,
}

macro_rules! name_enum {
    ($t:ty, $($v:ident => $s:literal),+) => {
        impl fmt::Display for $t {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(match self { $(Self::$v => $s),+ })
            }
        }
        impl FromStr for $t {
            type Err = AgentError;
            fn from_str(s: &str) -> Result<Self> {
                match s {
                    $($s => Ok(Self::$v),)+
                    other => Err(AgentError::Config(format!(
                        "`{other}` is not one of: {}", [$($s),+].join(", ")))),
                }
            }
        }
    };
}
name_enum!(Algo, Lvm => "lvm", Dreamer => "dreamer", Slac => "slac");
name_enum!(Preset, Paper => "paper", Cpu => "cpu", Smoke => "smoke");

/// Replay and update schedule, shared by all algorithms (the harness reads the schedule).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// B: sequences per model update.
    pub batch: usize,
    /// L: steps per sequence.
    pub seq_len: usize,
    pub replay_capacity: usize,
    /// Random-policy steps collected before learning starts.
    pub prefill_steps: usize,
    /// Model updates on the prefill data before the main loop (the paper's pretraining).
    pub pretrain_updates: usize,
    /// Every `train_every` env steps, `updates_per_train` updates.
    pub train_every: usize,
    pub updates_per_train: usize,
}

/// One algorithm's own sections, tagged by `algo`. In `run.toml` and a checkpoint's
/// `config.toml` the tag and the sections sit at the top level beside the shared settings
/// (`algo = "lvm"`, `[model]`, `[lvm]`), as they always have; serde refuses a section that
/// does not belong to the algorithm.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "algo", rename_all = "lowercase", deny_unknown_fields)]
pub enum AlgoConfig {
    /// LVM: the RSSM (`model`) and the imagination learner's LVM configuration.
    Lvm {
        model: RssmConfig,
        lvm: ImaginationConfig,
    },
    /// Dreamer v1: the RSSM and the imagination learner's Dreamer configuration.
    Dreamer {
        model: RssmConfig,
        dreamer: ImaginationConfig,
    },
    Slac {
        slac: SlacConfig,
    },
}

impl AlgoConfig {
    pub fn algo(&self) -> Algo {
        match self {
            AlgoConfig::Lvm { .. } => Algo::Lvm,
            AlgoConfig::Dreamer { .. } => Algo::Dreamer,
            AlgoConfig::Slac { .. } => Algo::Slac,
        }
    }

    /// The paper-size sections of `algo` (LVM's table; Dreamer v1's and SLAC's own defaults).
    pub fn paper(algo: Algo) -> AlgoConfig {
        match algo {
            Algo::Lvm => AlgoConfig::Lvm {
                model: RssmConfig::lvm_paper(),
                lvm: ImaginationConfig::lvm_paper(),
            },
            Algo::Dreamer => AlgoConfig::Dreamer {
                model: RssmConfig::dreamer_v1(),
                dreamer: ImaginationConfig::dreamer_v1(),
            },
            Algo::Slac => AlgoConfig::Slac {
                slac: SlacConfig::paper(),
            },
        }
    }

    /// The RSSM and imagination settings of a world-model algorithm (LVM, Dreamer).
    pub fn world_model(&self) -> Option<(&RssmConfig, &ImaginationConfig)> {
        match self {
            AlgoConfig::Lvm { model, lvm: imag }
            | AlgoConfig::Dreamer {
                model,
                dreamer: imag,
            } => Some((model, imag)),
            AlgoConfig::Slac { .. } => None,
        }
    }

    /// The name of the imagination section (`lvm` or `dreamer`), for error messages.
    fn section(&self) -> &'static str {
        match self {
            AlgoConfig::Lvm { .. } => "lvm",
            AlgoConfig::Dreamer { .. } => "dreamer",
            AlgoConfig::Slac { .. } => "slac",
        }
    }
}

/// Everything needed to build an agent: the settings every algorithm shares, and its own
/// sections ([`AlgoConfig`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AgentConfig {
    #[serde(flatten)]
    pub algorithm: AlgoConfig,
    pub preset: Preset,
    pub seed: u64,
    pub device: DeviceChoice,
    /// libtorch intra-op threads; 0 leaves libtorch's default.
    pub threads: i32,
    /// Camera bytes to network inputs and reconstruction targets (`pixels.rs`); older
    /// configurations, written before the choice existed, mean `fixed`.
    #[serde(default)]
    pub pixels: PixelScaling,
    /// `fp32`, or `bf16` mixed precision for the updates on the CPU (`precision.rs`); older
    /// configurations mean `fp32`.
    #[serde(default)]
    pub precision: crate::precision::Precision,
    pub train: TrainConfig,
}

impl AgentConfig {
    /// The preset's configuration for `algo`.
    pub fn preset(algo: Algo, preset: Preset) -> AgentConfig {
        let train = match algo {
            Algo::Slac => {
                let slac = SlacConfig::paper();
                TrainConfig {
                    batch: slac.model_batch,
                    seq_len: slac.seq_len,
                    replay_capacity: 100_000,
                    prefill_steps: 10_000,
                    pretrain_updates: 100_000,
                    train_every: 1,
                    updates_per_train: 1,
                }
            }
            Algo::Lvm | Algo::Dreamer => TrainConfig {
                batch: 50,
                seq_len: 50,
                replay_capacity: 1_000_000,
                prefill_steps: 5000,
                pretrain_updates: 100,
                train_every: 1000,
                updates_per_train: 100,
            },
        };
        let mut algorithm = AlgoConfig::paper(algo);
        if let AlgoConfig::Lvm { model, .. } | AlgoConfig::Dreamer { model, .. } = &mut algorithm {
            // Driving episodes terminate (road edge, stall) and the reward is floored at 0, so
            // the continuation head is what tells imagination that leaving the road ends all
            // reward. It is Dreamer v1's `pcont` option for such tasks; LVM's paper does not
            // mention it. On for both, in every preset (results/reference/ring-cpu/README.md).
            model.use_cont = true;
        }
        let mut cfg = AgentConfig {
            algorithm,
            preset,
            seed: 0,
            device: DeviceChoice::Cpu,
            threads: 0,
            pixels: PixelScaling::Fixed,
            precision: Default::default(),
            train,
        };
        match preset {
            Preset::Paper => {}
            Preset::Cpu => cfg.shrink_cpu(),
            Preset::Smoke => cfg.shrink_smoke(),
        }
        cfg
    }

    pub fn algo(&self) -> Algo {
        self.algorithm.algo()
    }

    /// Fits a 2-core CPU: one libtorch thread per job, so that `bench run` trains two jobs
    /// side by side (two one-thread jobs do more work than one two-thread job), and about a
    /// second per update on one core. Every change from the paper's values, and why, is listed
    /// in `results/reference/ring-cpu/README.md`; the tries behind each value are in
    /// `docs/learning-on-cpu.md`.
    fn shrink_cpu(&mut self) {
        self.threads = 1;
        // Every frame standardised on its own, so that dawn and dusk look like noon to the
        // encoder (`pixels.rs`).
        self.pixels = PixelScaling::PerFrame;
        self.train.replay_capacity = 200_000;
        match &mut self.algorithm {
            AlgoConfig::Lvm { model, lvm: imag }
            | AlgoConfig::Dreamer {
                model,
                dreamer: imag,
            } => {
                Self::shrink_world_model_cpu(model, imag);
                // 16 × 32 instead of 50 × 50: a fifth of the pixels per update.
                self.train.batch = 16;
                self.train.seq_len = 32;
                self.train.prefill_steps = 2000;
                // 80 updates per 1000 env steps: replay ratio 16·32·80/1000 ≈ 41 (paper: 250),
                // enough for the critics' target to settle within 20k env steps.
                self.train.updates_per_train = 80;
                self.train.pretrain_updates = 50;
            }
            AlgoConfig::Slac { slac: s } => {
                self.train.prefill_steps = 2000;
                // 1 % of the recipe's 100k, yet 1000 × 16 × 8 = 128k replayed steps: five
                // times LVM's and Dreamer's pretraining (50 × 16 × 32). Half the recipe, as
                // they keep, would cost more than the rest of the job.
                self.train.pretrain_updates = 1000;
                // One update per three env steps with SAC batches of 128: 43 replayed steps
                // per env step for the model and for SAC, 16.7 % of the recipe's 256, the same
                // share of its own recipe as LVM and Dreamer keep (41 of 250, 16.4 %)
                // (results/reference/README.md, "Budgets").
                self.train.train_every = 3;
                self.train.updates_per_train = 1;
                s.depth = 16;
                s.hidden = 128;
                s.feature_dim = 128;
                s.z2 = 128;
                s.sac_units = 128;
                s.sac_batch = 128;
                s.model_batch = 16;
                s.min_std = 0.1;
                self.train.batch = 16;
            }
        }
    }

    /// The `cpu` preset's networks for LVM and Dreamer alike.
    fn shrink_world_model_cpu(model: &mut RssmConfig, imag: &mut ImaginationConfig) {
        // Half the paper's state and a quarter of its CNN width: the world-model update is the
        // cost of training, and lane keeping on one road needs no more.
        *model = RssmConfig {
            deter: 128,
            stoch: 32,
            hidden: 128,
            depth: 16,
            dense_units: 128,
            ..model.clone()
        };
        // The paper's horizon, 15 decisions (1.5 s at action repeat 2), is kept: a shorter one
        // barely sees a speed change.
        imag.actor.units = 128;
        imag.critic_units = 128;
        // Pulls the actor's pre-tanh output (LVM) or mean (Dreamer) towards the neutral action
        // (coast, wheels straight), so that its tanh cannot saturate at full throttle. Not part
        // of either algorithm: both get it.
        imag.actor.preact_penalty = 0.1;
        // K = 2 keeps LVM's several-trajectories idea at half the imagination cost of 4.
        imag.traj_num = imag.traj_num.min(2);
    }

    /// Tiny networks and batches: an update in milliseconds, for tests.
    fn shrink_smoke(&mut self) {
        self.threads = 1;
        // As the cpu preset, so that the tests run its input path.
        self.pixels = PixelScaling::PerFrame;
        self.train = TrainConfig {
            batch: 4,
            seq_len: 8,
            replay_capacity: 10_000,
            prefill_steps: 64,
            pretrain_updates: 2,
            train_every: 16,
            updates_per_train: 2,
        };
        match &mut self.algorithm {
            AlgoConfig::Lvm { model, lvm: imag }
            | AlgoConfig::Dreamer {
                model,
                dreamer: imag,
            } => {
                *model = RssmConfig {
                    deter: 32,
                    stoch: 8,
                    hidden: 32,
                    depth: 4,
                    dense_units: 32,
                    free_nats: 0.0,
                    ..model.clone()
                };
                imag.horizon = 5;
                imag.actor.units = 32;
                imag.actor.layers = imag.actor.layers.min(2);
                imag.critic_units = 32;
                imag.critic_layers = 2;
            }
            AlgoConfig::Slac { slac: s } => {
                *s = SlacConfig {
                    z1: 8,
                    z2: 16,
                    depth: 4,
                    hidden: 32,
                    feature_dim: 32,
                    sac_batch: 8,
                    model_batch: 4,
                    seq_len: 4,
                    ..s.clone()
                };
                self.train.batch = 4;
                self.train.seq_len = 4;
            }
        }
    }

    /// The keys `--set` may name: the config's own TOML tree.
    pub fn schema(&self) -> Result<toml::Value> {
        crate::overrides::to_tree(self)
    }

    /// Applies `key=value` overrides in order, then validates.
    pub fn with_overrides<S: AsRef<str>>(self, overrides: &[S]) -> Result<AgentConfig> {
        for o in overrides {
            let (key, _) = crate::overrides::split_assignment(o.as_ref())?;
            if matches!(key, "algo" | "preset") {
                return Err(AgentError::Config(format!(
                    "`{key}` is chosen by --algo/--preset, not --set"
                )));
            }
        }
        let schema = self.schema()?;
        let cfg: AgentConfig = crate::overrides::apply(&self, &schema, overrides)?;
        cfg.validate()?;
        Ok(cfg)
    }

    pub fn to_toml(&self) -> Result<String> {
        toml::to_string(self).map_err(|e| AgentError::Config(e.to_string()))
    }

    pub fn from_toml(text: &str) -> Result<AgentConfig> {
        let cfg: AgentConfig =
            toml::from_str(text).map_err(|e| AgentError::Config(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks ranges; errors name the field.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &str, why: &str| Err(AgentError::Config(format!("`{field}` {why}")));
        if let Some(key) = crate::overrides::first_non_finite(&self.schema()?) {
            return bad(&key, "must be a finite number");
        }
        if self.train.batch == 0 || self.train.seq_len < 2 {
            return bad("train", "needs batch >= 1 and seq_len >= 2");
        }
        if self.threads < 0 {
            return bad("threads", "must be >= 0");
        }
        // The replay must hold at least one batch of distinct steps, or sampling can never
        // fill a batch (and fails mid-run, far from the setting that caused it).
        let largest_batch = match &self.algorithm {
            AlgoConfig::Slac { slac } => self.train.batch.max(slac.sac_batch),
            _ => self.train.batch,
        };
        let needed = largest_batch * self.train.seq_len;
        if self.train.replay_capacity < needed {
            return bad(
                "train.replay_capacity",
                &format!(
                    "must be >= batch × seq_len = {largest_batch} × {} = {needed} steps, got {}",
                    self.train.seq_len, self.train.replay_capacity
                ),
            );
        }
        match &self.algorithm {
            AlgoConfig::Lvm { model, lvm: imag }
            | AlgoConfig::Dreamer {
                model,
                dreamer: imag,
            } => {
                validate_model(model)?;
                validate_imagination(self.algorithm.section(), imag)
            }
            AlgoConfig::Slac { slac } => {
                slac.validate()?;
                if slac.seq_len != self.train.seq_len || slac.model_batch != self.train.batch {
                    return bad("slac.seq_len/model_batch", "must equal train.seq_len/batch");
                }
                Ok(())
            }
        }
    }
}

fn validate_model(m: &RssmConfig) -> Result<()> {
    let bad = |why: &str| Err(AgentError::Config(format!("`model` {why}")));
    if m.deter < 1 || m.stoch < 1 || m.hidden < 1 || m.depth < 1 || m.dense_units < 1 {
        return bad("sizes must be >= 1");
    }
    if m.image_std <= 0.0 || m.min_std < 0.0 || m.free_nats < 0.0 || m.lr <= 0.0 {
        return bad("image_std and lr must be > 0, min_std and free_nats >= 0");
    }
    Ok(())
}

fn validate_imagination(name: &str, c: &ImaginationConfig) -> Result<()> {
    let bad = |f: &str, why: &str| Err(AgentError::Config(format!("`{name}.{f}` {why}")));
    if c.traj_num < 1 {
        return bad("traj_num", "must be >= 1");
    }
    if c.horizon < 1 {
        return bad("horizon", "must be >= 1");
    }
    if !(1..=2).contains(&c.n_critics) {
        return bad("n_critics", "must be 1 or 2");
    }
    if !(0.0..=1.0).contains(&c.gamma) || !(0.0..=1.0).contains(&c.lambda) {
        return bad("gamma/lambda", "must lie in [0, 1]");
    }
    if c.max_rollouts < 1 {
        return bad("max_rollouts", "must be >= 1");
    }
    if c.expl_noise < 0.0 {
        return bad("expl_noise", "must be >= 0");
    }
    Ok(())
}

/// Applies `--set` overrides to the configs of several algorithms at once (one comparison):
/// a key is applied to every config that has its section (`model.deter` to LVM and Dreamer,
/// `lvm.traj_num` to LVM alone, `train.batch` to all); a key whose section no config has is
/// an error that lists which algorithm has which sections; a key missing inside a section
/// that exists is an error naming the algorithm.
pub fn apply_to_each<S: AsRef<str>>(
    configs: Vec<AgentConfig>,
    overrides: &[S],
) -> Result<Vec<AgentConfig>> {
    let labelled = configs
        .into_iter()
        .map(|c| (c.algo().to_string(), c))
        .collect();
    apply_to_each_labelled(labelled, overrides)
}

/// [`apply_to_each`] for configs that go by a label of their own (a harness variant such as
/// `lvm-one-critic`): errors name the label, and its algorithm beside it where they differ.
pub fn apply_to_each_labelled<S: AsRef<str>>(
    configs: Vec<(String, AgentConfig)>,
    overrides: &[S],
) -> Result<Vec<AgentConfig>> {
    let named = |label: &str, c: &AgentConfig| {
        if label == c.algo().to_string() {
            label.to_string()
        } else {
            format!("{label} ({})", c.algo())
        }
    };
    let schemas = configs
        .iter()
        .map(|(_, c)| c.schema())
        .collect::<Result<Vec<_>>>()?;
    let mut per_config: Vec<Vec<&str>> = vec![Vec::new(); configs.len()];
    for o in overrides {
        let o = o.as_ref();
        let (key, _) = crate::overrides::split_assignment(o)?;
        let section = key.split('.').next().unwrap_or(key);
        let holders: Vec<usize> = (0..configs.len())
            .filter(|&i| schemas[i].get(section).is_some())
            .collect();
        if holders.is_empty() {
            let listing: Vec<String> = configs
                .iter()
                .zip(&schemas)
                .map(|((label, c), s)| {
                    let mut keys: Vec<&str> = s
                        .as_table()
                        .map(|t| t.keys().map(String::as_str).collect())
                        .unwrap_or_default();
                    keys.retain(|k| *k != "algo");
                    keys.sort_unstable();
                    format!("{} has {}", named(label.as_str(), c), keys.join(", "))
                })
                .collect();
            return Err(AgentError::Config(format!(
                "unknown key `{key}`: no chosen algorithm has `{section}` ({})",
                listing.join("; ")
            )));
        }
        for i in holders {
            per_config[i].push(o);
        }
    }
    configs
        .into_iter()
        .zip(per_config)
        .map(|((label, c), sets)| {
            let name = named(label.as_str(), &c);
            c.with_overrides(&sets).map_err(|e| {
                AgentError::Config(format!(
                    "{name}: {}",
                    crate::overrides::strip_config_prefix(&e)
                ))
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn world_model(cfg: &AgentConfig) -> (&RssmConfig, &ImaginationConfig) {
        cfg.algorithm
            .world_model()
            .expect("a world-model algorithm")
    }

    #[test]
    fn presets_validate_and_round_trip_through_toml() {
        for algo in [Algo::Lvm, Algo::Dreamer, Algo::Slac] {
            for preset in [Preset::Paper, Preset::Cpu, Preset::Smoke] {
                let cfg = AgentConfig::preset(algo, preset);
                cfg.validate()
                    .unwrap_or_else(|e| panic!("{algo} {preset}: {e}"));
                let text = cfg.to_toml().unwrap();
                assert_eq!(AgentConfig::from_toml(&text).unwrap(), cfg, "{text}");
                assert_eq!(cfg.algo(), algo);
            }
        }
        let lvm = AgentConfig::preset(Algo::Lvm, Preset::Paper);
        let (m, l) = world_model(&lvm);
        assert_eq!((m.deter, m.stoch, m.lr), (256, 60, 1e-3));
        assert_eq!(
            (
                l.n_critics,
                l.actor_lr,
                l.critic_lr,
                l.actor.units,
                l.actor.layers
            ),
            (2, 1e-4, 1e-4, 256, 2)
        );
        assert!(l.traj_num > 1);
        let dreamer = AgentConfig::preset(Algo::Dreamer, Preset::Paper);
        let d = world_model(&dreamer).1;
        assert_eq!(
            (d.traj_num, d.n_critics, d.actor.kind),
            (1, 1, crate::actor::ActorKind::TanhNormal)
        );
    }

    /// Checkpoints and run.toml files written before the typed sections existed must read.
    #[test]
    fn the_toml_layout_is_the_flat_one_of_older_files_and_wrong_sections_are_refused() {
        let cfg = AgentConfig::preset(Algo::Lvm, Preset::Smoke);
        let text = cfg.to_toml().unwrap();
        let tree: toml::Table = toml::from_str(&text).unwrap();
        assert_eq!(tree["algo"].as_str(), Some("lvm"));
        for section in ["model", "lvm", "train"] {
            assert!(tree[section].is_table(), "{section} in {text}");
        }
        let slac_text = AgentConfig::preset(Algo::Slac, Preset::Smoke)
            .to_toml()
            .unwrap();
        // A Dreamer section in an LVM config, a SLAC section in an LVM config, an unknown key.
        let dreamer_section = text.replace("[lvm]", "[dreamer]");
        let slac_tree: toml::Table = toml::from_str(&slac_text).unwrap();
        let mut with_slac = tree.clone();
        with_slac.insert("slac".into(), slac_tree["slac"].clone());
        let mut unknown = tree.clone();
        unknown.insert("colour".into(), toml::Value::String("red".into()));
        for bad in [
            dreamer_section,
            toml::to_string(&with_slac).unwrap(),
            toml::to_string(&unknown).unwrap(),
        ] {
            assert!(AgentConfig::from_toml(&bad).is_err(), "accepted:\n{bad}");
        }
    }

    #[test]
    fn overrides_set_known_keys_and_reject_unknown_keys_and_wrong_types() {
        let base = AgentConfig::preset(Algo::Lvm, Preset::Smoke);
        let cfg = base
            .clone()
            .with_overrides(&[
                "lvm.traj_num=8",
                "model.lr=1",
                "lvm.actor.act=relu",
                "seed = 5",
            ])
            .unwrap();
        let (m, l) = world_model(&cfg);
        assert_eq!(
            (l.traj_num, m.lr, l.actor.act, cfg.seed),
            (8, 1.0, crate::nets::Activation::Relu, 5)
        );

        for (o, want) in [
            ("lvm.traj_nm=8", "unknown key `lvm.traj_nm`"),
            ("dreamer.horizon=3", "unknown key `dreamer.horizon`"),
            ("lvm.traj_num=many", "`lvm.traj_num` expects integer"),
            ("lvm.traj_num=2.5", "expects integer"),
            ("lvm.actor.act=sigmoid", "sigmoid"),
            ("lvm.n_critics=3", "n_critics"),
            ("model.lr=nan", "`model.lr` must be a finite number"),
            ("model.lr=inf", "`model.lr` must be a finite number"),
            (
                "train.replay_capacity=1",
                "`train.replay_capacity` must be >=",
            ),
            ("lvm", "not key=value"),
            ("algo=slac", "chosen by --algo"),
        ] {
            let e = base.clone().with_overrides(&[o]).unwrap_err().to_string();
            assert!(e.contains(want), "{o}: {e}");
        }
        let e = base
            .clone()
            .with_overrides(&["lvm.traj_nm=8"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("traj_num"), "lists the known keys: {e}");
    }

    #[test]
    fn overrides_aimed_at_one_algorithm_change_only_the_algorithms_that_have_the_section() {
        let configs = || {
            [Algo::Lvm, Algo::Dreamer, Algo::Slac]
                .map(|a| AgentConfig::preset(a, Preset::Smoke))
                .to_vec()
        };
        let out = apply_to_each(
            configs(),
            &["lvm.traj_num=8", "model.deter=64", "train.prefill_steps=99"],
        )
        .unwrap();
        let (lvm, dreamer, slac) = (&out[0], &out[1], &out[2]);
        assert_eq!(world_model(lvm).1.traj_num, 8);
        assert_eq!(world_model(dreamer).1.traj_num, 1, "Dreamer's K unchanged");
        assert_eq!(world_model(lvm).0.deter, 64);
        assert_eq!(world_model(dreamer).0.deter, 64);
        let slac_before = AgentConfig::preset(Algo::Slac, Preset::Smoke);
        assert_eq!(
            slac.algorithm, slac_before.algorithm,
            "SLAC has no model section"
        );
        for c in &out {
            assert_eq!(c.train.prefill_steps, 99, "{} shares train.*", c.algo());
        }

        let e = apply_to_each(configs()[1..].to_vec(), &["lvm.traj_num=8"])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("no chosen algorithm has `lvm`")
                && e.contains("dreamer has")
                && e.contains("slac has"),
            "{e}"
        );
        let e = apply_to_each(configs(), &["dreamer.traj_nm=2"])
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("config: dreamer:"),
            "names the algorithm: {e}"
        );
    }
}
