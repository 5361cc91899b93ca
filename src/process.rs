//! The two process-level calls that std has no safe form of. Both are one libc call each, so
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
