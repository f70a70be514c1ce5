//! The `grouser` binary: parses the command line and hands over to `cli` (glue only).

mod cli;

fn main() -> std::process::ExitCode {
    keep_freed_memory();
    cli::main()
}

/// Keep freed blocks of up to 64 MiB in glibc's heap instead of returning each to the
/// kernel: the runner allocates and frees column buffers of a row group (512 KiB each)
/// once per row group and chunk, and with glibc's defaults every one of them was a fresh
/// `mmap`, zero-filled page by page (12 % of a one-thread run in page faults). The heap
/// still shrinks at exit; the peak memory is the same.
fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator tunables; it is called before any thread starts.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 64 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 128 << 20);
    }
}
