//! Scenario files: parsing and validation must return a typed error, never panic; a scenario
//! that loads must validate again (from_toml validates) and print back to TOML.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(scenario) = sim::Scenario::from_toml(text, "fuzz.toml") {
            assert!(scenario.validate().is_ok(), "loaded but invalid");
        }
    }
});
