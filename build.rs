//! Links `bench` against gperftools' tcmalloc (Debian's `libtcmalloc-minimal4`, which
//! scripts/setup installs) where the machine has it. Linked into the executable, its `malloc`
//! and `free` take the place of glibc's for the whole process, libtorch's C++ allocations
//! included: libtorch allocates and frees a few hundred tensors per update, and glibc's
//! free-list work was a tenth of a bf16 `cpu`-preset update (docs/performance.md has the
//! measurement). The allocator does not change what is computed, so results stay the same bits.
//! Without the library (or with `BENCH_ALLOCATOR=system`) bench links glibc's as before, and
//! says so in `bench doctor`.
use std::path::Path;

const LIBRARY: &str = "libtcmalloc_minimal.so.4";
const SEARCHED: [&str; 4] = [
    "/usr/lib/x86_64-linux-gnu",
    "/usr/lib/aarch64-linux-gnu",
    "/usr/lib64",
    "/usr/lib",
];

fn main() {
    println!("cargo:rerun-if-env-changed=BENCH_ALLOCATOR");
    println!("cargo::rustc-check-cfg=cfg(bench_tcmalloc)");
    for dir in SEARCHED {
        println!("cargo:rerun-if-changed={dir}/{LIBRARY}");
    }
    let system = std::env::var("BENCH_ALLOCATOR").is_ok_and(|v| v == "system");
    let linux = std::env::var("CARGO_CFG_TARGET_OS").is_ok_and(|os| os == "linux");
    let found = SEARCHED
        .iter()
        .find(|dir| Path::new(dir).join(LIBRARY).exists());
    match found {
        Some(dir) if linux && !system => {
            // As a library of the crate, not a trailing link argument: it then comes before
            // the C library in the executable's list of needed libraries, which is the order
            // the loader resolves `malloc` in. `process::allocator` names `tc_malloc`, so the
            // linker keeps the library (it drops one nothing refers to).
            println!("cargo:rustc-link-search=native={dir}");
            println!("cargo:rustc-link-lib=dylib:+verbatim={LIBRARY}");
            println!("cargo:rustc-cfg=bench_tcmalloc");
        }
        _ => {}
    }
}
