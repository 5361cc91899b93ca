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

/// Everything needed to build an agent. Exactly one of `lvm`, `dreamer`, `slac` is present,
/// matching `algo`; `model` is the RSSM of LVM and Dreamer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AgentConfig {
    pub algo: Algo,
    pub preset: Preset,
    pub seed: u64,
    pub device: DeviceChoice,
    /// libtorch intra-op threads; 0 leaves libtorch's default.
    pub threads: i32,
    /// Camera bytes to network inputs and reconstruction targets (`pixels.rs`); older
    /// configurations, written before the choice existed, mean `fixed`.
    #[serde(default)]
    pub pixels: PixelScaling,
    pub train: TrainConfig,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<RssmConfig>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lvm: Option<ImaginationConfig>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dreamer: Option<ImaginationConfig>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slac: Option<SlacConfig>,
}

impl AgentConfig {
    /// The preset's configuration for `algo`.
    pub fn preset(algo: Algo, preset: Preset) -> AgentConfig {
        let paper_train = TrainConfig {
            batch: 50,
            seq_len: 50,
            replay_capacity: 1_000_000,
            prefill_steps: 5000,
            pretrain_updates: 100,
            train_every: 1000,
            updates_per_train: 100,
        };
        let mut cfg = AgentConfig {
            algo,
            preset,
            seed: 0,
            device: DeviceChoice::Cpu,
            threads: 0,
            pixels: PixelScaling::Fixed,
            train: paper_train,
            model: None,
            lvm: None,
            dreamer: None,
            slac: None,
        };
        match algo {
            Algo::Lvm => {
                cfg.model = Some(RssmConfig::lvm_paper());
                cfg.lvm = Some(ImaginationConfig::lvm_paper());
            }
            Algo::Dreamer => {
                cfg.model = Some(RssmConfig::dreamer_v1());
                cfg.dreamer = Some(ImaginationConfig::dreamer_v1());
            }
            Algo::Slac => {
                let slac = SlacConfig::paper();
                cfg.train = TrainConfig {
                    batch: slac.model_batch,
                    seq_len: slac.seq_len,
                    replay_capacity: 100_000,
                    prefill_steps: 10_000,
                    pretrain_updates: 100_000,
                    train_every: 1,
                    updates_per_train: 1,
                };
                cfg.slac = Some(slac);
            }
        }
        match preset {
            Preset::Paper => {}
            Preset::Cpu => cfg.shrink_cpu(),
            Preset::Smoke => cfg.shrink_smoke(),
        }
        cfg
    }

    /// Fits a 2-core CPU: one libtorch thread per job, so that `bench run` trains two jobs
    /// side by side (two one-thread jobs do more work than one two-thread job), and about a
    /// second per update on one core. Every change from the paper's values, and why, is listed
    /// in `results/reference/ring-cpu/README.md`; the numbers below are the ones measured there.
    fn shrink_cpu(&mut self) {
        self.threads = 1;
        // Every frame standardised on its own: under the paper's fixed scaling, trained seeds
        // failed their evaluation episodes at dawn and dusk and nowhere else (`pixels.rs`).
        self.pixels = PixelScaling::PerFrame;
        self.train.replay_capacity = 200_000;
        if let Some(m) = &mut self.model {
            // Half the paper's state and a quarter of its CNN width: the world-model update is
            // the cost of training, and lane keeping on one road needs no more.
            *m = RssmConfig {
                deter: 128,
                stoch: 32,
                hidden: 128,
                depth: 16,
                dense_units: 128,
                ..m.clone()
            };
        }
        for imag in [&mut self.lvm, &mut self.dreamer].into_iter().flatten() {
            // The paper's horizon, 15 decisions (1.5 s at action repeat 2), is kept: at 10,
            // seeds still braked to stalls late in training (try 8 against try 9 in
            // docs/learning-on-cpu.md), and 1 s of imagination barely sees a speed change.
            imag.actor.units = 128;
            imag.critic_units = 128;
            // LVM's deterministic actor otherwise saturated at full throttle (19 m/s against
            // v0 = 10) within 20k steps and could not come back; at 0.01 seeds still drifted
            // to 17 m/s or braked to a stall. The pull is towards the neutral action: coast,
            // wheels straight.
            if imag.actor.kind == crate::actor::ActorKind::Deterministic {
                imag.actor.preact_penalty = 0.1;
            }
            // K = 2 keeps LVM's several-trajectories idea at half the imagination cost of 4.
            imag.traj_num = imag.traj_num.min(2);
        }
        match self.algo {
            Algo::Slac => {
                self.train.prefill_steps = 2000;
                self.train.pretrain_updates = 1000;
                // One update per six env steps (three decisions at action repeat 2): a SLAC
                // update costs about a quarter of an LVM one, so SLAC spends about half the
                // compute of LVM and Dreamer (80 updates per 1000 env steps) on the same env
                // steps. Issue 5 fixes the env-step budget; this was parity at 40 updates.
                self.train.train_every = 6;
                self.train.updates_per_train = 1;
                if let Some(s) = &mut self.slac {
                    s.depth = 16;
                    s.hidden = 128;
                    s.feature_dim = 128;
                    s.z2 = 128;
                    s.sac_units = 128;
                    s.sac_batch = 64;
                    s.model_batch = 16;
                    s.min_std = 0.1;
                    self.train.batch = 16;
                }
            }
            _ => {
                // 16 × 32 instead of 50 × 50: a fifth of the pixels per update.
                self.train.batch = 16;
                self.train.seq_len = 32;
                self.train.prefill_steps = 2000;
                // 80 updates per 1000 env steps: replay ratio 16·32·80/1000 ≈ 41 (paper: 250).
                // At 40 the critics' target was still climbing linearly at 20k and evaluations
                // swung between stalls and over-speed (docs/learning-on-cpu.md, try 12); 80
                // costs about 35 min per job on one core, inside the hour per seed.
                self.train.updates_per_train = 80;
                self.train.pretrain_updates = 50;
            }
        }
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
        if let Some(m) = &mut self.model {
            *m = RssmConfig {
                deter: 32,
                stoch: 8,
                hidden: 32,
                depth: 4,
                dense_units: 32,
                free_nats: 0.0,
                ..m.clone()
            };
        }
        for imag in [&mut self.lvm, &mut self.dreamer].into_iter().flatten() {
            imag.horizon = 5;
            imag.actor.units = 32;
            imag.actor.layers = imag.actor.layers.min(2);
            imag.critic_units = 32;
            imag.critic_layers = 2;
        }
        if let Some(s) = &mut self.slac {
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

    /// Applies `key=value` overrides in order, then validates.
    pub fn with_overrides<S: AsRef<str>>(self, overrides: &[S]) -> Result<AgentConfig> {
        let mut value =
            toml::Value::try_from(&self).map_err(|e| AgentError::Config(e.to_string()))?;
        for o in overrides {
            set_dotted(&mut value, o.as_ref())?;
        }
        let cfg: AgentConfig = value
            .try_into()
            .map_err(|e: toml::de::Error| AgentError::Config(e.message().to_string()))?;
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

    /// Checks ranges and that the sections match the algorithm; errors name the field.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &str, why: &str| Err(AgentError::Config(format!("`{field}` {why}")));
        let present = [
            ("lvm", self.lvm.is_some()),
            ("dreamer", self.dreamer.is_some()),
            ("slac", self.slac.is_some()),
        ];
        for (name, is) in present {
            if is != (name == self.algo.to_string()) {
                return bad(
                    name,
                    &format!("section must be present exactly when algo = {name}"),
                );
            }
        }
        if self.model.is_some() == (self.algo == Algo::Slac) {
            return bad("model", "section is the RSSM of lvm and dreamer only");
        }
        if self.train.batch == 0 || self.train.seq_len < 2 {
            return bad("train", "needs batch >= 1 and seq_len >= 2");
        }
        if self.threads < 0 {
            return bad("threads", "must be >= 0");
        }
        if let Some(m) = &self.model {
            if m.deter < 1 || m.stoch < 1 || m.hidden < 1 || m.depth < 1 || m.dense_units < 1 {
                return bad("model", "sizes must be >= 1");
            }
            if m.image_std <= 0.0 || m.min_std < 0.0 || m.free_nats < 0.0 || m.lr <= 0.0 {
                return bad(
                    "model",
                    "image_std and lr must be > 0, min_std and free_nats >= 0",
                );
            }
        }
        for (name, imag) in [("lvm", &self.lvm), ("dreamer", &self.dreamer)] {
            let Some(c) = imag else { continue };
            if c.traj_num < 1 {
                return bad(&format!("{name}.traj_num"), "must be >= 1");
            }
            if c.horizon < 1 {
                return bad(&format!("{name}.horizon"), "must be >= 1");
            }
            if !(1..=2).contains(&c.n_critics) {
                return bad(&format!("{name}.n_critics"), "must be 1 or 2");
            }
            if !(0.0..=1.0).contains(&c.gamma) || !(0.0..=1.0).contains(&c.lambda) {
                return bad(&format!("{name}.gamma/lambda"), "must lie in [0, 1]");
            }
            if c.max_rollouts < 1 {
                return bad(&format!("{name}.max_rollouts"), "must be >= 1");
            }
            if c.expl_noise < 0.0 {
                return bad(&format!("{name}.expl_noise"), "must be >= 0");
            }
        }
        if let Some(s) = &self.slac {
            s.validate()?;
            if s.seq_len != self.train.seq_len || s.model_batch != self.train.batch {
                return bad("slac.seq_len/model_batch", "must equal train.seq_len/batch");
            }
        }
        Ok(())
    }
}

/// Sets `a.b.c` in a TOML tree to the parsed `value`, refusing unknown keys and type changes.
fn set_dotted(root: &mut toml::Value, assignment: &str) -> Result<()> {
    let err = |m: String| Err(AgentError::Config(m));
    let Some((key, raw)) = assignment.split_once('=') else {
        return err(format!("override `{assignment}` is not key=value"));
    };
    let (key, raw) = (key.trim(), raw.trim());
    if matches!(key, "algo" | "preset") {
        return err(format!("`{key}` is chosen by --algo/--preset, not --set"));
    }
    let mut node = root;
    let mut walked = Vec::new();
    for part in key.split('.') {
        let table = match node {
            toml::Value::Table(t) => t,
            _ => {
                return err(format!(
                    "`{}` is a value, not a section: `{key}` has no such key",
                    walked.join(".")
                ))
            }
        };
        if !table.contains_key(part) {
            let mut known: Vec<&str> = table.keys().map(String::as_str).collect();
            known.sort_unstable();
            let place = if walked.is_empty() {
                "the top level".to_string()
            } else {
                format!("`{}`", walked.join("."))
            };
            return err(format!(
                "unknown key `{key}`: {place} has {}",
                known.join(", ")
            ));
        }
        walked.push(part);
        node = table.get_mut(part).expect("checked");
    }
    if node.is_table() {
        return err(format!("`{key}` is a section; set one of its keys"));
    }
    // Parse as a TOML value; a bare word (an enum name like `relu`) is taken as a string.
    let parsed = toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()));
    let new = match (&*node, parsed) {
        (toml::Value::Float(_), toml::Value::Integer(i)) => toml::Value::Float(i as f64),
        (old, new) if std::mem::discriminant(old) == std::mem::discriminant(&new) => new,
        (old, _) => return err(format!("`{key}` expects {}, got `{raw}`", old.type_str())),
    };
    *node = new;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_validate_and_round_trip_through_toml() {
        for algo in [Algo::Lvm, Algo::Dreamer, Algo::Slac] {
            for preset in [Preset::Paper, Preset::Cpu, Preset::Smoke] {
                let cfg = AgentConfig::preset(algo, preset);
                cfg.validate()
                    .unwrap_or_else(|e| panic!("{algo} {preset}: {e}"));
                let text = cfg.to_toml().unwrap();
                assert_eq!(AgentConfig::from_toml(&text).unwrap(), cfg, "{text}");
            }
        }
        let lvm = AgentConfig::preset(Algo::Lvm, Preset::Paper);
        let (m, l) = (lvm.model.unwrap(), lvm.lvm.unwrap());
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
        let d = AgentConfig::preset(Algo::Dreamer, Preset::Paper)
            .dreamer
            .unwrap();
        assert_eq!(
            (d.traj_num, d.n_critics, d.actor.kind),
            (1, 1, crate::actor::ActorKind::TanhNormal)
        );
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
        let l = cfg.lvm.as_ref().unwrap();
        assert_eq!(
            (
                l.traj_num,
                cfg.model.as_ref().unwrap().lr,
                l.actor.act,
                cfg.seed
            ),
            (8, 1.0, crate::nets::Activation::Relu, 5)
        );

        let e = base
            .clone()
            .with_overrides(&["lvm.traj_nm=8"])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("unknown key `lvm.traj_nm`") && e.contains("traj_num"),
            "{e}"
        );
        let e = base
            .clone()
            .with_overrides(&["dreamer.horizon=3"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown key `dreamer.horizon`"), "{e}");
        let e = base
            .clone()
            .with_overrides(&["lvm.traj_num=many"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("`lvm.traj_num` expects integer"), "{e}");
        let e = base
            .clone()
            .with_overrides(&["lvm.traj_num=2.5"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("expects integer"), "{e}");
        let e = base
            .clone()
            .with_overrides(&["lvm.actor.act=sigmoid"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("sigmoid"), "{e}");
        let e = base
            .clone()
            .with_overrides(&["lvm.n_critics=3"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("n_critics"), "{e}");
        assert!(base.clone().with_overrides(&["lvm"]).is_err());
        assert!(base.with_overrides(&["algo=slac"]).is_err());
    }
}
