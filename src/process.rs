//! The process-level calls that std has no safe form of. Each is one or two libc calls, so
//! the workspace's `unsafe_code = "deny"` is lifted here only.

/// Restores the default action of SIGPIPE (Rust ignores it), so that `bench ... | head -1`
/// ends quietly like any Unix tool instead of panicking in `println!` on a closed pipe. Not
/// for workers: they ignore a closed stdout and stop when their stdin closes.
#[allow(unsafe_code)]
pub fn default_sigpipe() {
    // SAFETY: setting a signal disposition to SIG_DFL has no memory-safety preconditions;
    // called first thing in `main`, before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Ends the process now with `code`, without atexit handlers or static destructors. A worker
/// whose parent died calls this from its watcher thread: `std::process::exit` would run
/// libtorch's static destructors while the main thread is still inside a libtorch call, which
/// then panics with a C++ backtrace. What is on disk is as safe as after a SIGKILL, which
/// checkpoints and CSVs are built to survive.
#[allow(unsafe_code)]
pub fn exit_now(code: i32) -> ! {
    // SAFETY: `_exit` only ends the process; nothing runs after it.
    unsafe { libc::_exit(code) }
}

/// Keeps freed memory in glibc's heap instead of handing it back to the kernel. A world-model
/// update allocates and frees activation buffers of up to ~100 MB (B·T images × 32 channels ×
/// 31×31), larger than glibc's largest mmap threshold; by default each is mmap'ed, zeroed
/// page by page on first touch and unmapped again, every update. That page-fault work was a
/// fifth of the update's time (`perf`: `exc_page_fault`, `clear_page_erms`); keeping the
/// memory costs a higher but flat resident size. No effect on results.
#[allow(unsafe_code)]
pub fn retain_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes allocator tunables; called first thing in `main`, before
    // libtorch or any other thread allocates.
    unsafe {
        libc::mallopt(libc::M_MMAP_MAX, 0);
        libc::mallopt(libc::M_TRIM_THRESHOLD, libc::c_int::MAX);
    }
}

#[cfg(bench_tcmalloc)]
#[allow(unsafe_code)]
extern "C" {
    fn tc_malloc(size: usize) -> *mut libc::c_void;
}

/// Which `malloc` this process runs on: tcmalloc when `build.rs` linked it and the loader
/// resolves `malloc` to it (its `malloc` is `tc_malloc` itself), else the C library's. Asked
/// of the loader, so it reports what runs, not what was meant to.
#[allow(unsafe_code)]
pub fn allocator() -> &'static str {
    #[cfg(bench_tcmalloc)]
    {
        // SAFETY: dlsym with RTLD_DEFAULT only looks a name up; the pointers are compared,
        // never called. The name is a NUL-terminated literal.
        let malloc = unsafe { libc::dlsym(libc::RTLD_DEFAULT, c"malloc".as_ptr()) };
        if std::ptr::eq(malloc.cast_const(), (tc_malloc as *const ()).cast()) {
            "tcmalloc (gperftools)"
        } else {
            "the C library's (tcmalloc is linked but the loader resolves malloc elsewhere)"
        }
    }
    #[cfg(not(bench_tcmalloc))]
    "the C library's (tcmalloc not found at build time: scripts/setup installs it)"
}
