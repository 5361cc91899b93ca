//! `--set key=value` overrides (newline-separated), for the agents' config of every algorithm
//! and preset and for the harness's `run.*` keys; a config that accepts them must validate or
//! say why not.
#![no_main]

use agents::config::{AgentConfig, Algo, Preset};

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let sets: Vec<&str> = text.split('\n').collect();
    for algo in Algo::ALL {
        for preset in [Preset::Smoke, Preset::Paper] {
            if let Ok(cfg) = AgentConfig::preset(algo, preset).with_overrides(&sets) {
                let _ = cfg.validate();
                let _ = cfg.to_toml();
            }
        }
    }
    let (harness_sets, _) = bench::run::plan::split_overrides(
        &sets.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
    );
    if let Ok(harness) =
        bench::run::plan::HarnessConfig::preset(Preset::Smoke).with_overrides(&harness_sets)
    {
        let _ = harness.validate();
    }
});
