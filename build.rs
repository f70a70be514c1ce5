//! Build script: records the git commit the binary is built from, for `grouser --version`.
//!
//! Also sets the link arguments that keep the shipped Linux binary small (`link_args`).
//!
//! `GROUSER_GIT_COMMIT` is the commit: taken from the environment at build time when set
//! (packagers building from a source tarball), else from `git` in the source tree (with
//! `-dirty` when tracked files differ from the commit), else `unknown`. A build never
//! fails for want of git.

use std::path::Path;
use std::process::Command;

/// The package's folder, as cargo sets it when it runs this script (not `env!` at the
/// script's compile time: a target folder moved to another checkout would run the old
/// checkout's git, or none).
fn manifest_dir() -> std::path::PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| ".".into())
}

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git")
        .args(args)
        .current_dir(manifest_dir())
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    Some(String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    println!("cargo:rerun-if-env-changed=GROUSER_GIT_COMMIT");
    println!("cargo:rerun-if-changed=build.rs");
    let commit = match std::env::var("GROUSER_GIT_COMMIT") {
        Ok(c) if !c.trim().is_empty() => c.trim().to_string(),
        _ => from_git().unwrap_or_else(|| "unknown".to_string()),
    };
    println!("cargo:rustc-env=GROUSER_GIT_COMMIT={commit}");
    link_args();
}

/// The release binary on Linux (issue 12, "≤ 40 MB"; the profile's
/// `split-debuginfo = "packed"` puts grouser's debug info into `grouser.dwp` beside it, but
/// for its line tables): the DWARF left in it (those line tables, the split units'
/// skeletons and std's precompiled debug info) compressed with zlib, which std's backtraces,
/// gdb, perf and addr2line read (not zstd: std's backtraces cannot); and the objects'
/// local symbols discarded (52,000 of 81,000 symbols, 1.6 MB: labels of exception
/// tables and constants, and functions private to one codegen unit). A backtrace still
/// names grouser's frames (inlined ones too, from the .dwp) and std's, with file and line;
/// a copy of the binary without its .dwp keeps file and line, and names only the frames
/// the symbol table has; a dependency's function private to its codegen unit loses its
/// name. For `perf` with every function
/// named, build with `GROUSER_KEEP_SYMBOLS=1`. Bins only: tests and benches link as before.
fn link_args() {
    println!("cargo:rerun-if-env-changed=GROUSER_KEEP_SYMBOLS");
    let linux = std::env::var("CARGO_CFG_TARGET_OS").is_ok_and(|os| os == "linux");
    let release = std::env::var("PROFILE").is_ok_and(|p| p == "release");
    if !(linux && release) {
        return;
    }
    println!("cargo:rustc-link-arg-bins=-Wl,--compress-debug-sections=zlib");
    // lld's -O2 also merges strings that are the tail of another (0.25 MB of names).
    println!("cargo:rustc-link-arg-bins=-Wl,-O2");
    let keep = std::env::var("GROUSER_KEEP_SYMBOLS").is_ok_and(|v| !v.is_empty() && v != "0");
    if !keep {
        println!("cargo:rustc-link-arg-bins=-Wl,--discard-all");
    }
}

fn from_git() -> Option<String> {
    // Only a repository whose top level is this package counts (not a parent folder's).
    let top = git(&["rev-parse", "--show-toplevel"])?;
    let here = manifest_dir().canonicalize().ok()?;
    if Path::new(&top).canonicalize().ok()? != here {
        return None;
    }
    let hash = git(&["rev-parse", "--short=12", "HEAD"])?;
    // Rebuild when HEAD moves (a commit, a checkout) or the index changes; source edits
    // rerun cargo's build anyway, and with it this script through `src`.
    for p in ["HEAD", "index", "packed-refs"] {
        if let Some(path) = git(&["rev-parse", "--path-format=absolute", "--git-path", p]) {
            println!("cargo:rerun-if-changed={path}");
        }
    }
    if let Some(r) = git(&["symbolic-ref", "-q", "HEAD"])
        && let Some(path) = git(&["rev-parse", "--path-format=absolute", "--git-path", &r])
    {
        println!("cargo:rerun-if-changed={path}");
    }
    println!("cargo:rerun-if-changed=src");
    let dirty = git(&["status", "--porcelain", "--untracked-files=no"])
        .map(|s| !s.is_empty())
        .unwrap_or(false);
    Some(if dirty { format!("{hash}-dirty") } else { hash })
}
