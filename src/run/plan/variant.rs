//! `--variant NAME=ALGO:KEY=VALUE[,KEY=VALUE...]`: a labelled configuration of an algorithm
//! inside one run (an ablation such as `lvm-one-critic=lvm:lvm.n_critics=1`). Its config is
//! ALGO's preset, then the shared `--set` overrides that apply to ALGO, then its own; its
//! jobs write into `NAME/seed-K` and `bench report` shows it as a row of its own.

use agents::config::Algo;
use anyhow::{bail, Result};
use serde::{Deserialize, Serialize};

/// One `--variant`, as given (the resolved config is in `Plan::agents` under `name`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Variant {
    /// The label: its jobs' folder and its row in the report.
    pub name: String,
    pub algo: Algo,
    /// Its own `KEY=VALUE` overrides, applied after the shared `--set` ones.
    pub overrides: Vec<String>,
}

/// Top-level settings that are the run's, the same for every job, and so no variant's own.
const RUN_WIDE: [(&str, &str); 3] = [
    ("device", "every job of a run uses one device (`--device`)"),
    ("threads", "every job of a run has the same thread count"),
    ("seed", "each job's seed comes from `--seeds`"),
];

/// Names a variant may not take: the algorithms (their folders) and the run's own folders.
fn reserved(name: &str) -> bool {
    name.parse::<Algo>().is_ok() || name == "slurm"
}

/// Parses one `--variant` argument; the overrides' keys are checked later, against the
/// algorithm's config (see [`super::settings::Settings::agents`]).
pub fn parse(raw: &str) -> Result<Variant> {
    let usage = "expected NAME=ALGO:KEY=VALUE[,KEY=VALUE...], e.g. \
                 lvm-one-critic=lvm:lvm.n_critics=1";
    let Some((name, rest)) = raw.split_once('=') else {
        bail!("--variant `{raw}`: {usage}");
    };
    let name = name.trim();
    let (algo, sets) = match rest.split_once(':') {
        Some((a, s)) => (a.trim(), s),
        None => (rest.trim(), ""),
    };
    let well_formed = name.starts_with(|c: char| c.is_ascii_lowercase())
        && name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-');
    if !well_formed {
        bail!(
            "--variant `{raw}`: the name `{name}` must start with a lower-case letter and hold \
             only lower-case letters, digits and `-` (it names the jobs' folders); {usage}"
        );
    }
    if reserved(name) {
        bail!(
            "--variant `{raw}`: the name `{name}` is taken (an algorithm's or the run's own \
             folder); choose another, e.g. `{name}-ablation`"
        );
    }
    let algo: Algo = algo
        .parse()
        .map_err(|e| anyhow::anyhow!("--variant {name}: unknown algorithm: {e}"))?;
    let overrides = split_overrides(sets);
    if overrides.is_empty() {
        bail!(
            "--variant {name}: no overrides after `{algo}:`; a variant without any would \
             repeat {algo}'s jobs (add `{algo}` to --algo for that). {usage}"
        );
    }
    for o in &overrides {
        let Some((key, _)) = o.split_once('=') else {
            bail!("--variant {name}: `{o}` is not KEY=VALUE ({usage})");
        };
        let key = key.trim();
        if key.starts_with("run.") {
            bail!(
                "--variant {name}: `{key}` is a harness setting, the same for every job of a \
                 run; set it with --set"
            );
        }
        if let Some((_, why)) = RUN_WIDE.iter().find(|(k, _)| *k == key) {
            bail!("--variant {name}: `{key}` cannot differ between jobs: {why}");
        }
    }
    Ok(Variant {
        name: name.to_string(),
        algo,
        overrides,
    })
}

/// `KEY=VALUE,KEY=VALUE`: a piece without `=` continues the value before it, so that a
/// TOML array (`[1,2]`) stays one value.
fn split_overrides(sets: &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for piece in sets.split(',') {
        match out.last_mut() {
            _ if piece.trim().is_empty() => {}
            Some(last) if !piece.contains('=') => {
                last.push(',');
                last.push_str(piece.trim());
            }
            _ => out.push(piece.trim().to_string()),
        }
    }
    out
}

/// Every `--variant` of a command, each name once.
pub fn parse_all(raws: &[String]) -> Result<Vec<Variant>> {
    let mut out: Vec<Variant> = Vec::new();
    for raw in raws {
        let v = parse(raw)?;
        if out.iter().any(|o| o.name == v.name) {
            bail!(
                "--variant: `{}` is given twice; each variant needs a name of its own",
                v.name
            );
        }
        out.push(v);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_name_algorithm_and_overrides() {
        let v = parse("lvm-k1=lvm:lvm.traj_num=1, model.use_cont=false").unwrap();
        assert_eq!(v.name, "lvm-k1");
        assert_eq!(v.algo, Algo::Lvm);
        assert_eq!(v.overrides, ["lvm.traj_num=1", "model.use_cont=false"]);
        let v = parse("x=dreamer:a.b=[1,2],c=3").unwrap();
        assert_eq!(v.overrides, ["a.b=[1,2]", "c=3"]);
    }

    #[test]
    fn refuses_bad_names_algorithms_and_run_wide_keys() {
        let err = |raw: &str| parse(raw).unwrap_err().to_string();
        assert!(err("LVM-x=lvm:a=1").contains("lower-case"));
        assert!(err("-x=lvm:a=1").contains("must start"));
        assert!(err("a_b=lvm:a=1").contains("`a_b`"));
        assert!(err("dreamer=lvm:a=1").contains("is taken"));
        assert!(err("slurm=lvm:a=1").contains("is taken"));
        assert!(err("x=ppo:a=1").contains("unknown algorithm"));
        assert!(err("x=lvm").contains("no overrides"));
        assert!(err("x=lvm:").contains("no overrides"));
        assert!(err("x").contains("expected NAME=ALGO"));
        assert!(err("x=lvm:run.steps=5").contains("harness setting"));
        assert!(err("x=lvm:device=cuda").contains("cannot differ"));
        let twice = parse_all(&["a=lvm:x=1".into(), "a=slac:y=2".into()]).unwrap_err();
        assert!(twice.to_string().contains("`a` is given twice"), "{twice}");
    }
}
