//! Compiles the CPU-autocast shim (csrc/autocast.cpp) against the headers of the libtorch that
//! tch links (`LIBTORCH`, which .cargo/config.toml points at the venv's torch).
use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-changed=csrc/autocast.cpp");
    println!("cargo:rerun-if-env-changed=LIBTORCH");
    let Some(root) = std::env::var_os("LIBTORCH").map(PathBuf::from) else {
        panic!("LIBTORCH is not set: run scripts/setup (it installs libtorch into .venv/)");
    };
    let include = root.join("include");
    cc::Build::new()
        .cpp(true)
        .file("csrc/autocast.cpp")
        .include(&include)
        .include(include.join("torch/csrc/api/include"))
        .flag("-std=c++17")
        .flag("-D_GLIBCXX_USE_CXX11_ABI=1")
        .warnings(false)
        .compile("agents_autocast");
}
