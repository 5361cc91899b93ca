//! Every numeric setting's documented range, declared beside the settings it bounds (each
//! settings type's `RANGES`, each algorithm's [`crate::algorithm::Algorithm::ranges`]) and
//! checked here, in one place, on a config's TOML tree: the error names the dotted key, the
//! range and the value. `bench config show` prints the same ranges, so what is checked is
//! what is documented. Checks that relate several keys (the replay holds a batch, SLAC's
//! sequence length equals the schedule's) stay with the algorithm's `validate`.

use crate::error::{AgentError, Result};

/// The values a numeric setting may take (bounds inclusive unless said).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Range {
    /// `>= x`.
    AtLeast(f64),
    /// `> x` (a rate, a scale that must not vanish).
    Above(f64),
    /// `[lo, hi]`.
    Within(f64, f64),
}

impl Range {
    pub fn contains(&self, v: f64) -> bool {
        match *self {
            Range::AtLeast(x) => v >= x,
            Range::Above(x) => v > x,
            Range::Within(lo, hi) => (lo..=hi).contains(&v),
        }
    }
}

impl std::fmt::Display for Range {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Range::AtLeast(x) => write!(f, ">= {x}"),
            Range::Above(x) => write!(f, "> {x}"),
            Range::Within(lo, hi) => write!(f, "in [{lo}, {hi}]"),
        }
    }
}

/// One setting's range, by its key within its section (`lr`, `actor.units`), and what a
/// value means where the number alone does not say it (`threads = 0`).
#[derive(Clone, Copy, Debug)]
pub struct Setting {
    pub key: &'static str,
    pub range: Range,
    pub means: Option<&'static str>,
}

/// `key` must be `>= x`.
pub const fn at_least(key: &'static str, x: f64) -> Setting {
    Setting {
        key,
        range: Range::AtLeast(x),
        means: None,
    }
}

/// `key` must be `> x`.
pub const fn above(key: &'static str, x: f64) -> Setting {
    Setting {
        key,
        range: Range::Above(x),
        means: None,
    }
}

/// `key` must lie in `[lo, hi]`.
pub const fn within(key: &'static str, lo: f64, hi: f64) -> Setting {
    Setting {
        key,
        range: Range::Within(lo, hi),
        means: None,
    }
}

impl Setting {
    /// The same range, with what its values mean.
    pub const fn meaning(self, means: &'static str) -> Setting {
        Setting {
            means: Some(means),
            ..self
        }
    }

    /// The range as `config show` prints it: `> 0`, `>= 0 (0: ...)`.
    pub fn describe(&self) -> String {
        match self.means {
            Some(m) => format!("{} ({m})", self.range),
            None => self.range.to_string(),
        }
    }
}

/// A block of settings under one section of a config (`model`, `lvm`, `train`; `""` for the
/// top level).
pub type Section = (&'static str, &'static [Setting]);

/// The dotted key of `setting` in `section`.
pub fn dotted(section: &str, setting: &Setting) -> String {
    if section.is_empty() {
        setting.key.to_string()
    } else {
        format!("{section}.{}", setting.key)
    }
}

fn lookup<'a>(tree: &'a toml::Value, key: &str) -> Option<&'a toml::Value> {
    key.split('.').try_fold(tree, |node, part| node.get(part))
}

fn number(v: &toml::Value) -> Option<f64> {
    match v {
        toml::Value::Integer(i) => Some(*i as f64),
        toml::Value::Float(f) => Some(*f),
        _ => None,
    }
}

/// Checks every declared setting present in `tree` (an unset optional setting is absent);
/// the first out of range is an error: "`lvm.actor_lr` must be > 0, got -1". `prefix` goes
/// before each key in the message (`run.` for the harness, whose tree has no such section).
pub fn check(tree: &toml::Value, sections: &[Section], prefix: &str) -> Result<()> {
    for (section, settings) in sections {
        for s in *settings {
            let key = dotted(section, s);
            let Some(v) = lookup(tree, &key).and_then(number) else {
                continue;
            };
            if !v.is_finite() {
                return Err(AgentError::Config(format!(
                    "`{prefix}{key}` must be a finite number, got {v}"
                )));
            }
            if !s.range.contains(v) {
                return Err(AgentError::Config(format!(
                    "`{prefix}{key}` must be {}, got {}",
                    s.describe(),
                    shown(v, lookup(tree, &key))
                )));
            }
        }
    }
    Ok(())
}

/// A value as the user wrote it: an integer without a decimal point.
fn shown(f: f64, original: Option<&toml::Value>) -> String {
    match original {
        Some(toml::Value::Integer(i)) => i.to_string(),
        _ => f.to_string(),
    }
}

/// The range declared for `key` (dotted, within the tree `sections` describe).
pub fn range_of<'a>(sections: &'a [Section], key: &str) -> Option<&'a Setting> {
    sections
        .iter()
        .flat_map(|(section, settings)| settings.iter().map(move |s| (section, s)))
        .find(|(section, s)| dotted(section, s) == key)
        .map(|(_, s)| s)
}

/// The numeric keys of `tree` that no section declares a range for: empty for every config
/// the tests build, so a new setting (or a new algorithm) cannot go unchecked.
pub fn undeclared(tree: &toml::Value, sections: &[Section]) -> Vec<String> {
    fn walk(node: &toml::Value, path: &mut Vec<String>, out: &mut Vec<String>) {
        match node {
            toml::Value::Table(t) => {
                for (k, v) in t {
                    path.push(k.clone());
                    walk(v, path, out);
                    path.pop();
                }
            }
            v if number(v).is_some() => out.push(path.join(".")),
            _ => {}
        }
    }
    let mut numeric = Vec::new();
    walk(tree, &mut Vec::new(), &mut numeric);
    numeric.retain(|k| range_of(sections, k).is_none());
    numeric
}

/// The declared keys that `tree` lacks: a range left behind by a renamed setting.
pub fn stale(tree: &toml::Value, sections: &[Section]) -> Vec<String> {
    sections
        .iter()
        .flat_map(|(section, settings)| settings.iter().map(move |s| dotted(section, s)))
        .filter(|k| lookup(tree, k).is_none())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const SETTINGS: &[Setting] = &[above("lr", 0.0), at_least("n", 1.0), within("g", 0.0, 1.0)];

    fn tree(text: &str) -> toml::Value {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn out_of_range_values_name_their_key_range_and_value() {
        let ok = tree("[m]\nlr = 0.1\nn = 2\ng = 1.0\n");
        check(&ok, &[("m", SETTINGS)], "").unwrap();
        for (text, want) in [
            ("[m]\nlr = -1.0\n", "`m.lr` must be > 0, got -1"),
            ("[m]\nn = 0\n", "`m.n` must be >= 1, got 0"),
            ("[m]\ng = 1.5\n", "`m.g` must be in [0, 1], got 1.5"),
            ("[m]\nlr = nan\n", "`m.lr` must be a finite number"),
        ] {
            let e = check(&tree(text), &[("m", SETTINGS)], "").unwrap_err();
            assert!(e.to_string().contains(want), "{text}: {e}");
        }
    }

    #[test]
    fn undeclared_and_stale_keys_are_found() {
        let t = tree("[m]\nlr = 0.1\nn = 2\nextra = 3\nname = \"x\"\n");
        assert_eq!(undeclared(&t, &[("m", SETTINGS)]), ["m.extra"]);
        assert_eq!(stale(&t, &[("m", SETTINGS)]), ["m.g"]);
    }
}
