//! Resolved agent configuration: algorithm, preset, dotted overrides.
//!
//! A config is built from a preset (`paper`, `cpu`, `smoke`) for one algorithm, then
//! `--set key=value` overrides are applied through its TOML form: the key must already exist
//! (a typo is an error, never a new setting) and the value must have the key's type. Each
//! algorithm's own presets and checks are in its module (see the registry, `crate::algos`);
//! this module holds what every algorithm shares.

use crate::algorithm::name_enum;
pub use crate::algos::{Algo, AlgoConfig};
use crate::checkpoint::SavedConfig;
use crate::device::DeviceChoice;
use crate::error::{AgentError, Result};
use crate::pixels::PixelScaling;
use crate::precision::{Precision, Resolution};
use crate::ranges::{at_least, within, Section, Setting};
use crate::shared::Shared;
pub use crate::shared::TrainConfig;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// The paper's sizes (LVM's table; Dreamer v1's and SLAC's own defaults for theirs).
    Paper,
    /// Small enough to train on a 2-core CPU.
    Cpu,
    /// Tiny, for tests.
    Smoke,
}

name_enum!(Preset, Paper => "paper", Cpu => "cpu", Smoke => "smoke");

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
    /// `auto` (bf16 where the hardware has it), `fp32`, or `bf16` mixed precision for the
    /// updates (`precision.rs`); configurations written before `auto` existed mean `fp32`.
    #[serde(default = "Precision::before_auto")]
    pub precision: Precision,
    /// What `precision` resolved to where the run was planned, and why: the jobs use it, so
    /// that a run resumed or evaluated on another machine keeps its precision. Absent until
    /// resolved, and in configurations written before `auto` existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub precision_resolved: Option<Resolution>,
    pub train: TrainConfig,
}

impl AgentConfig {
    /// The preset's configuration for `algo`.
    pub fn preset(algo: Algo, preset: Preset) -> AgentConfig {
        let algorithm = AlgoConfig::paper(algo);
        let train = algorithm.sections().paper_schedule();
        let mut cfg = AgentConfig {
            algorithm,
            preset,
            seed: 0,
            device: DeviceChoice::Cpu,
            threads: 0,
            pixels: PixelScaling::Fixed,
            precision: Precision::Auto,
            precision_resolved: None,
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

    /// The settings the shell and the learners take from the config.
    pub fn shared(&self) -> Shared {
        Shared {
            seed: self.seed,
            device: self.device,
            pixels: self.pixels,
            precision: self.effective_precision(),
            train: self.train.clone(),
        }
    }

    /// Records what `precision` resolves to on this machine (see `precision_resolved`).
    pub fn resolve_precision(&mut self) -> Result<&Resolution> {
        let resolution = crate::precision::resolve(self.precision, self.device)?;
        Ok(self.precision_resolved.insert(resolution))
    }

    /// The precision the updates run at: the recorded resolution, else `precision` itself
    /// (`auto` then resolves where the autocast guard is made).
    pub fn effective_precision(&self) -> Precision {
        self.precision_resolved
            .as_ref()
            .map_or(self.precision, |r| r.precision)
    }

    /// Fits a 2-core CPU: one libtorch thread per job, so that `bench run` trains two jobs
    /// side by side. Every change from the paper's values, and why, is listed in
    /// `results/reference/ring-cpu/README.md`; the tries behind each value are in
    /// `docs/learning-on-cpu.md`. The algorithm's own changes are its
    /// [`crate::algorithm::Algorithm::shrink_cpu`].
    fn shrink_cpu(&mut self) {
        self.threads = 1;
        // Every frame standardised on its own, so that dawn and dusk look like noon to the
        // encoder (`pixels.rs`).
        self.pixels = PixelScaling::PerFrame;
        self.train.replay_capacity = 200_000;
        self.algorithm.sections_mut().shrink_cpu(&mut self.train);
    }

    /// Tiny networks and batches, for tests.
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
        self.algorithm.sections_mut().shrink_smoke(&mut self.train);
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

    /// Every numeric setting's range, by section: the shared ones, then the algorithm's.
    pub fn ranges(&self) -> Vec<Section> {
        let mut all = vec![("", SHARED_RANGES), ("train", TRAIN_RANGES)];
        all.extend(self.algorithm.sections().ranges());
        all
    }

    /// Checks every setting's range ([`AgentConfig::ranges`], in one place: `crate::ranges`),
    /// then what relates settings to each other; errors name the field.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &str, why: &str| Err(AgentError::Config(format!("`{field}` {why}")));
        let tree = self.schema()?;
        if let Some(key) = crate::overrides::first_non_finite(&tree) {
            return bad(&key, "must be a finite number");
        }
        crate::ranges::check(&tree, &self.ranges(), "")?;
        if let Some(r) = &self.precision_resolved {
            if r.precision == Precision::Auto {
                return bad(
                    "precision_resolved.precision",
                    "must be fp32 or bf16, never auto",
                );
            }
        }
        // The replay must hold at least one batch of distinct steps, or sampling can never
        // fill a batch (and fails mid-run, far from the setting that caused it).
        let largest_batch = self.algorithm.sections().largest_batch(&self.train);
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
        self.algorithm.sections().validate(&self.train)
    }
}

/// The ranges of the settings every algorithm shares (the top level of the config).
const SHARED_RANGES: &[Setting] = &[
    at_least("seed", 0.0).meaning("each job's own: --seeds N gives seeds 0 to N-1"),
    within("threads", 0.0, 1024.0)
        .meaning("libtorch threads per job; 0: the cores divided among the jobs run at once"),
];

/// The replay and update schedule's ranges (`train.*`).
const TRAIN_RANGES: &[Setting] = &[
    at_least("batch", 1.0),
    at_least("seq_len", 2.0),
    at_least("replay_capacity", 1.0).meaning("and at least batch × seq_len"),
    at_least("prefill_steps", 0.0),
    at_least("pretrain_updates", 0.0),
    at_least("train_every", 1.0).meaning("env steps between training rounds"),
    at_least("updates_per_train", 1.0).meaning("0 would train nothing"),
];

impl SavedConfig for AgentConfig {
    fn to_toml(&self) -> Result<String> {
        AgentConfig::to_toml(self)
    }

    fn same_as(&self, text: &str) -> Result<bool> {
        Ok(&AgentConfig::from_toml(text)? == self)
    }

    fn differences(&self, text: &str) -> Vec<String> {
        let (Ok(saved), Ok(now)) = (toml::from_str::<toml::Value>(text), self.schema()) else {
            return Vec::new();
        };
        let (mut saved_leaves, mut now_leaves) = (Vec::new(), Vec::new());
        leaves(&saved, &mut String::new(), &mut saved_leaves);
        leaves(&now, &mut String::new(), &mut now_leaves);
        let find = |all: &[(String, String)], k: &str| {
            all.iter()
                .find(|(key, _)| key == k)
                .map_or("absent".to_string(), |(_, v)| v.clone())
        };
        let mut keys: Vec<&String> = saved_leaves
            .iter()
            .chain(&now_leaves)
            .map(|(k, _)| k)
            .collect();
        keys.sort();
        keys.dedup();
        keys.into_iter()
            .filter_map(|k| {
                let (was, is) = (find(&saved_leaves, k), find(&now_leaves, k));
                (was != is).then(|| format!("`{k}` (saved {was}, now {is})"))
            })
            .collect()
    }
}

/// Every leaf of `tree` as (dotted key, value as TOML writes it).
fn leaves(tree: &toml::Value, path: &mut String, out: &mut Vec<(String, String)>) {
    match tree {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let len = path.len();
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(k);
                leaves(v, path, out);
                path.truncate(len);
            }
        }
        v => out.push((path.clone(), v.to_string())),
    }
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

    use crate::imagination::ImaginationConfig;
    use crate::rssm::RssmConfig;

    fn world_model(cfg: &AgentConfig) -> (&RssmConfig, &ImaginationConfig) {
        cfg.algorithm
            .world_model()
            .expect("a world-model algorithm")
    }

    #[test]
    fn presets_validate_and_round_trip_through_toml() {
        for algo in Algo::ALL {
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
        // Every algorithm's sections refuse an unknown key and the other algorithms' own
        // sections.
        let trees = Algo::ALL.map(|a| {
            let text = AgentConfig::preset(a, Preset::Smoke).to_toml().unwrap();
            toml::from_str::<toml::Table>(&text).unwrap()
        });
        for (a, tree) in Algo::ALL.iter().zip(&trees) {
            let mut unknown = tree.clone();
            unknown.insert("colour".into(), toml::Value::String("red".into()));
            let bad = toml::to_string(&unknown).unwrap();
            assert!(
                AgentConfig::from_toml(&bad).is_err(),
                "{a} took colour:\n{bad}"
            );
            for (b, other) in Algo::ALL.iter().zip(&trees).filter(|(b, _)| b != &a) {
                let own = other
                    .iter()
                    .filter(|(k, v)| v.is_table() && !tree.contains_key(*k));
                for (key, section) in own {
                    let mut with = tree.clone();
                    with.insert(key.clone(), section.clone());
                    let bad = toml::to_string(&with).unwrap();
                    assert!(
                        AgentConfig::from_toml(&bad).is_err(),
                        "{a} took {b}'s {key}"
                    );
                }
            }
        }
    }

    /// Every numeric setting of every algorithm (a new one included: `Algo::ALL`) has a
    /// declared range, and no declared range names a setting that is gone.
    #[test]
    fn every_numeric_setting_of_every_algorithm_has_a_range() {
        for algo in Algo::ALL {
            for preset in [Preset::Paper, Preset::Cpu, Preset::Smoke] {
                let cfg = AgentConfig::preset(algo, preset);
                let tree = cfg.schema().unwrap();
                let ranges = cfg.ranges();
                let undeclared = crate::ranges::undeclared(&tree, &ranges);
                assert!(undeclared.is_empty(), "{algo}: no range for {undeclared:?}");
                let stale = crate::ranges::stale(&tree, &ranges);
                assert!(stale.is_empty(), "{algo}: ranges of no setting {stale:?}");
            }
        }
    }

    /// A checkpoint's refusal names the settings that differ (a job's seed edited in run.toml).
    #[test]
    fn a_config_that_differs_names_the_keys() {
        let saved = AgentConfig::preset(Algo::Lvm, Preset::Smoke);
        let text = saved.to_toml().unwrap();
        let now = AgentConfig { seed: 7, ..saved };
        assert_eq!(now.differences(&text), ["`seed` (saved 0, now 7)"]);
    }

    /// The settings issue 32 found unchecked, each refused with its key and range.
    #[test]
    fn out_of_range_agent_settings_are_refused_naming_the_key() {
        let cases = [
            (
                Algo::Lvm,
                "lvm.actor_lr=-1",
                "`lvm.actor_lr` must be > 0, got -1",
            ),
            (
                Algo::Lvm,
                "lvm.critic_lr=-0.1",
                "`lvm.critic_lr` must be > 0",
            ),
            (
                Algo::Dreamer,
                "model.grad_clip=-1",
                "`model.grad_clip` must be > 0",
            ),
            (
                Algo::Lvm,
                "model.kl_scale=-1",
                "`model.kl_scale` must be >= 0",
            ),
            (
                Algo::Dreamer,
                "model.cont_scale=-2",
                "`model.cont_scale` must be >= 0",
            ),
            (
                Algo::Lvm,
                "model.adam_eps=0",
                "`model.adam_eps` must be > 0, got 0",
            ),
            (
                Algo::Dreamer,
                "dreamer.adam_eps=-1",
                "`dreamer.adam_eps` must be > 0",
            ),
            (
                Algo::Lvm,
                "lvm.actor.units=0",
                "`lvm.actor.units` must be >= 1",
            ),
            (
                Algo::Lvm,
                "train.train_every=0",
                "`train.train_every` must be >= 1",
            ),
            (
                Algo::Slac,
                "train.updates_per_train=0",
                "`train.updates_per_train` must be >= 1",
            ),
            (
                Algo::Slac,
                "slac.alpha_lr=-1",
                "`slac.alpha_lr` must be > 0",
            ),
            (
                Algo::Slac,
                "slac.tau=2",
                "`slac.tau` must be in [0, 1], got 2",
            ),
            (Algo::Lvm, "threads=5000", "`threads` must be in [0, 1024]"),
            (Algo::Lvm, "threads=-1", "`threads` must be in [0, 1024]"),
        ];
        for (algo, set, want) in cases {
            let e = AgentConfig::preset(algo, Preset::Smoke)
                .with_overrides(&[set])
                .unwrap_err()
                .to_string();
            assert!(e.contains(want), "{algo} {set}: {e}");
        }
        // The same ranges hold for a config read from a file (run.toml, a checkpoint's).
        let text = AgentConfig::preset(Algo::Lvm, Preset::Smoke)
            .to_toml()
            .unwrap()
            .replace("actor_lr = 0.0001", "actor_lr = -1.0");
        let e = AgentConfig::from_toml(&text).unwrap_err().to_string();
        assert!(e.contains("`lvm.actor_lr` must be > 0"), "{e}");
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
                "model.lr=NaN",
                "`model.lr` must be a finite number, got `NaN`",
            ),
            (
                "model.lr=1e400",
                "`model.lr` must be a finite number, got `1e400`",
            ),
            ("model.lr=-Infinity", "`model.lr` must be a finite number"),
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
