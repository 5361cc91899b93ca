//! Compiles the C++ shims (csrc/: CPU autocast, the bf16 ELU kernel, the fused Adam step) against the headers of the
//! libtorch that tch links (`LIBTORCH`, which .cargo/config.toml points at the venv's torch).
use std::path::PathBuf;

fn main() {
    const SOURCES: [&str; 3] = ["csrc/autocast.cpp", "csrc/elu_bf16.cpp", "csrc/adam.cpp"];
    for source in SOURCES {
        println!("cargo:rerun-if-changed={source}");
    }
    println!("cargo:rerun-if-env-changed=LIBTORCH");
    let Some(root) = std::env::var_os("LIBTORCH").map(PathBuf::from) else {
        panic!("LIBTORCH is not set: run scripts/setup (it installs libtorch into .venv/)");
    };
    let include = root.join("include");
    cc::Build::new()
        .cpp(true)
        .files(SOURCES)
        .include(&include)
        .include(include.join("torch/csrc/api/include"))
        .flag("-std=c++17")
        .flag("-D_GLIBCXX_USE_CXX11_ABI=1")
        // The ELU loops must vectorise in every profile, dev and test included, with fused
        // multiply-adds where the CPU has them.
        .opt_level(3)
        .flag("-ffp-contract=fast")
        .warnings(false)
        .compile("agents_autocast");
}
