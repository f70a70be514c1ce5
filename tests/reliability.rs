//! The runner against concurrent runs, damaged checkpoints and hostile input (issue 11):
//! the output folder's lock, chunk integrity on resume and merge, `--fresh`, planted
//! links, hostile command lines and manifests, special and oversized files, external
//! outputs of every column type, I/O errors that name the path, the exit-code contract,
//! SIGINT/SIGTERM, and kill-and-resume at random moments (also after a damaged chunk).

mod common;

use common::*;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn spawn_run(cwd: &Path, args: &[&str]) -> Child {
    Command::new(BIN)
        .args(args)
        .current_dir(cwd)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn grouser")
}

/// `grouser run STUDY --out OUT` on one thread with every chunk checkpointed (not only
/// those after the run's first 30 s), for tests that watch the chunks appear.
fn spawn_checkpointed_run(cwd: &Path, study: &Path, out: &Path) -> Child {
    spawn_run(
        cwd,
        &[
            "run",
            s(study),
            "--out",
            s(out),
            "--threads",
            "1",
            "--checkpoint-after",
            "0",
        ],
    )
}

fn chunk_count(dir: &Path) -> usize {
    names(dir)
        .iter()
        .filter(|n| n.starts_with("chunk-") && n.ends_with(".parquet"))
        .count()
}

/// Wait until `cond` holds (or the child ends: then panic with `what`).
fn wait_for(child: &mut Child, what: &str, cond: impl Fn() -> bool) {
    let t = Instant::now();
    while !cond() {
        if let Some(st) = child.try_wait().unwrap() {
            panic!("{what}: the run ended ({st}) first");
        }
        assert!(t.elapsed() < Duration::from_secs(120), "{what}: timed out");
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn metadata(p: &Path, key: &str) -> Option<String> {
    grouser::output::read_metadata(p)
        .unwrap()
        .into_iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v)
}

fn sample_ids(p: &Path) -> Vec<u64> {
    let df = grouser::output::read(p).unwrap();
    df.column("sample")
        .unwrap()
        .u64()
        .unwrap()
        .iter()
        .map(|v| v.unwrap())
        .collect()
}

// ---------------------------------------------------------------------------------------
// 1. The lock

#[test]
fn a_second_run_on_a_locked_folder_exits_1_at_once_naming_the_holder() {
    let tmp = TempDir::new("lock");
    let study = root().join("tests/studies/resume.toml");
    let out = tmp.join("out");
    let mut a = spawn_checkpointed_run(tmp.path(), &study, &out);
    wait_for(&mut a, "the first run's lock", || {
        chunk_count(&out.join("chunks")) >= 1
    });
    // Another seed and --fresh: before the lock, this mixed seeds in samples.parquet.
    let other = study_copy(&tmp, "resume.toml", |t| {
        t.replace("seed = 7", "seed = 2023")
    });
    let t = Instant::now();
    let b = grouser(tmp.path(), &["run", s(&other), "--out", s(&out), "--fresh"]);
    expect_code(&b, 1, "second run on a locked folder");
    let err = stderr(&b);
    assert!(
        err.contains(&format!("pid {} on host", a.id()))
            && err.contains("in use by another grouser process"),
        "{err}"
    );
    assert!(t.elapsed() < Duration::from_secs(5), "refused at once");
    let st = a.wait_with_output().unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let samples = out.join("samples.parquet");
    assert_eq!(metadata(&samples, "grouser.seed").as_deref(), Some("7"));
    assert!(sample_ids(&samples).into_iter().eq(0..32768));
    assert!(!out.join("grouser.lock").exists(), "released at the end");
    assert!(temp_files(&out).is_empty() && temp_files(&out.join("chunks")).is_empty());

    // A lock whose holder is gone (killed) is stale: noted and taken over.
    fs::write(
        out.join("grouser.lock"),
        "pid = 999999999\nhost = elsewhere\ncommand = grouser run old\n",
    )
    .unwrap();
    let c = grouser(tmp.path(), &["run", s(&study), "--out", s(&out)]);
    expect_code(&c, 0, "run after a stale lock");
    assert!(
        stderr(&c).contains("stale lock (pid 999999999 on host elsewhere"),
        "{}",
        stderr(&c)
    );
}

// ---------------------------------------------------------------------------------------
// 2. Chunk integrity

/// Make a finished run look like one killed after its last chunk was committed (its
/// manifest back to `state = running`; run it with --keep-chunks), so that the next run
/// resumes and verifies its chunks.
fn unfinish(out: &Path) {
    let m = out.join("manifest.txt");
    let t = fs::read_to_string(&m).unwrap();
    assert!(t.contains("state = finished"), "{t}");
    fs::write(&m, t.replace("state = finished", "state = running")).unwrap();
}

fn garble(p: &Path, at: u64) {
    use std::io::{Seek, SeekFrom, Write};
    let mut f = fs::OpenOptions::new().write(true).open(p).unwrap();
    f.seek(SeekFrom::Start(at)).unwrap();
    f.write_all(&[0xA5; 64]).unwrap();
}

#[test]
fn damaged_copied_and_unrecorded_chunks_are_named_moved_aside_and_recomputed() {
    let tmp = TempDir::new("damaged");
    let study = root().join("tests/studies/small.toml");
    let out = tmp.join("out");
    expect_code(
        &grouser(
            tmp.path(),
            &["run", s(&study), "--out", s(&out), "--keep-chunks"],
        ),
        0,
        "first run",
    );
    unfinish(&out);
    let reference = bytes(&out.join("samples.parquet"));
    let ch = out.join("chunks");
    let chunk = |c: u64| ch.join(format!("chunk-{c:08}.parquet"));
    let record = |c: u64| ch.join(format!("chunk-{c:08}.commit"));
    garble(&chunk(3), 4000);
    fs::copy(chunk(4), chunk(5)).unwrap(); // chunk 5 replaced by chunk 4 ...
    fs::copy(record(4), record(5)).unwrap(); // ... with its record
    fs::remove_file(record(6)).unwrap();
    let len = fs::metadata(chunk(7)).unwrap().len();
    fs::OpenOptions::new()
        .write(true)
        .open(chunk(7))
        .unwrap()
        .set_len(len / 2)
        .unwrap();
    let o = grouser(tmp.path(), &["run", s(&study), "--out", s(&out)]);
    expect_code(&o, 0, "resume over damaged chunks");
    let err = stderr(&o);
    for (c, why) in [
        (3, "differ from those committed"),
        (5, "its record says chunk 4"),
        (6, "no commit record"),
        (7, "bytes, "),
    ] {
        let line = err
            .lines()
            .find(|l| l.starts_with(&format!("warning: chunk {c} (")))
            .unwrap_or_else(|| panic!("chunk {c} not named:\n{err}"));
        assert!(line.contains(why) && line.contains("moved it to"), "{line}");
        assert!(
            out.join(format!("chunks/damaged/chunk-{c:08}.parquet"))
                .exists(),
            "chunk {c} moved aside, not deleted"
        );
    }
    let summary = String::from_utf8_lossy(&o.stdout);
    assert!(
        summary.contains("\n  1280 resumed from checkpoints"),
        "{summary}"
    );
    assert_eq!(bytes(&out.join("samples.parquet")), reference);
}

#[test]
fn a_finished_run_removes_its_chunks_and_a_rerun_says_it_is_done() {
    let tmp = TempDir::new("finished");
    let study = root().join("tests/studies/small.toml");
    let out = tmp.join("out");
    expect_code(
        &grouser(tmp.path(), &["run", s(&study), "--out", s(&out)]),
        0,
        "run",
    );
    assert!(!out.join("chunks").exists(), "{:?}", names(&out));
    let m = fs::read_to_string(out.join("manifest.txt")).unwrap();
    assert!(m.contains("state = finished"), "{m}");
    let files: Vec<(String, Vec<u8>)> = names(&out)
        .into_iter()
        .filter(|n| n.ends_with(".parquet"))
        .map(|n| {
            let b = bytes(&out.join(&n));
            (n, b)
        })
        .collect();
    let listed: Vec<&str> = files.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(listed, ["local.parquet", "samples.parquet"]);
    let o = grouser(tmp.path(), &["run", s(&study), "--out", s(&out)]);
    expect_code(&o, 0, "rerun of a finished run");
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("small: already finished in")
            && String::from_utf8_lossy(&o.stdout).contains("rerun with --fresh"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    for (n, b) in &files {
        assert!(bytes(&out.join(n)) == *b, "{n} rewritten by the rerun");
    }

    // --keep-chunks keeps them; they hold only the varied and derived parameters, and
    // the final file is the same.
    let kept = tmp.join("kept");
    expect_code(
        &grouser(
            tmp.path(),
            &["run", s(&study), "--out", s(&kept), "--keep-chunks"],
        ),
        0,
        "run --keep-chunks",
    );
    assert_eq!(chunk_count(&kept.join("chunks")), 1536 / 64);
    let chunk = grouser::output::read(&kept.join("chunks/chunk-00000000.parquet")).unwrap();
    let cols: Vec<String> = chunk
        .get_column_names()
        .iter()
        .map(|c| c.to_string())
        .collect();
    let outputs = ["p_m", "v_m_s", "F_n_N", "F_tx_N", "F_g_N", "F_x_N"];
    let mut want = vec!["sample", "block", "w_w_m", "m_kg", "k_x_m", "phi_rad", "s"];
    want.extend(outputs);
    want.extend(["status", "reason"]);
    assert_eq!(cols, want);
    let all = grouser::output::read(&kept.join("samples.parquet")).unwrap();
    assert_eq!(all.width(), 2 + 22 + outputs.len() + 2, "every parameter");
    assert!(bytes(&kept.join("samples.parquet")) == files[1].1);
}

#[test]
fn a_damaged_trajectory_file_is_caught_too() {
    let tmp = TempDir::new("damaged-traj");
    let study = root().join("tests/studies/trajectory.toml");
    let out = tmp.join("out");
    expect_code(
        &grouser(
            tmp.path(),
            &["run", s(&study), "--out", s(&out), "--keep-chunks"],
        ),
        0,
        "first run",
    );
    unfinish(&out);
    let reference = bytes(&out.join("trajectories.parquet"));
    garble(&out.join("chunks/traj-00000001.parquet"), 600);
    let o = grouser(tmp.path(), &["run", s(&study), "--out", s(&out)]);
    expect_code(&o, 0, "resume over a damaged trajectory file");
    assert!(
        stderr(&o).contains("warning: chunk 1 (")
            && stderr(&o).contains("the bytes of traj-00000001.parquet differ"),
        "{}",
        stderr(&o)
    );
    assert_eq!(bytes(&out.join("trajectories.parquet")), reference);
}

#[test]
fn merge_refuses_duplicated_foreign_and_damaged_chunks() {
    let tmp = TempDir::new("merge-integrity");
    let study = root().join("tests/studies/small.toml");
    let out = tmp.join("out");
    for k in 0..3 {
        let shard = format!("{k}/3");
        expect_code(
            &grouser(
                tmp.path(),
                &["run", s(&study), "--out", s(&out), "--shard", &shard],
            ),
            0,
            "shard",
        );
    }
    let shards = out.join("shards");
    let sh = |k: u64| shards.join(format!("shard-{k}-of-3/chunks"));
    let merge = || grouser(tmp.path(), &["merge", "--out", s(&out), s(&shards)]);

    // A chunk of shard 0 copied into shard 1 (a duplicate).
    fs::copy(
        sh(0).join("chunk-00000000.parquet"),
        sh(1).join("chunk-00000000.parquet"),
    )
    .unwrap();
    let m = merge();
    expect_code(&m, 1, "merge with a duplicated chunk");
    assert!(
        stderr(&m).contains("holds chunk 0, which belongs to another shard"),
        "{}",
        stderr(&m)
    );
    fs::remove_file(sh(1).join("chunk-00000000.parquet")).unwrap();

    // A chunk (with its record) from a shard run of another seed.
    let other = study_copy(&tmp, "small.toml", |t| t.replace("seed = 11", "seed = 12"));
    let foreign = tmp.join("foreign");
    expect_code(
        &grouser(
            tmp.path(),
            &["run", s(&other), "--out", s(&foreign), "--shard", "1/3"],
        ),
        0,
        "foreign shard",
    );
    let fch = foreign.join("shards/shard-1-of-3/chunks");
    let first = names(&sh(1))
        .into_iter()
        .find(|n| n.ends_with(".parquet"))
        .unwrap();
    let rec = first.replace(".parquet", ".commit");
    let keep = (bytes(&sh(1).join(&first)), bytes(&sh(1).join(&rec)));
    fs::copy(fch.join(&first), sh(1).join(&first)).unwrap();
    fs::copy(fch.join(&rec), sh(1).join(&rec)).unwrap();
    let m = merge();
    expect_code(&m, 1, "merge with a foreign chunk");
    assert!(
        stderr(&m).contains("belongs to another study"),
        "{}",
        stderr(&m)
    );
    assert!(
        stderr(&m).contains("--shard 1/3"),
        "the rerun command: {}",
        stderr(&m)
    );
    fs::write(sh(1).join(&first), &keep.0).unwrap();
    fs::write(sh(1).join(&rec), &keep.1).unwrap();

    // Garbled bytes: the record is right, the hash is not.
    garble(
        &sh(2).join(
            names(&sh(2))
                .into_iter()
                .find(|n| n.ends_with(".parquet"))
                .unwrap(),
        ),
        3000,
    );
    let m = merge();
    expect_code(&m, 1, "merge with a garbled chunk");
    assert!(
        stderr(&m).contains("is damaged: the bytes of chunk-"),
        "{}",
        stderr(&m)
    );
    assert!(!out.join("samples.parquet").exists(), "no partial output");
    assert!(temp_files(&out).is_empty(), "{:?}", names(&out));

    // Rerunning the shard recomputes it; the merge then equals an unsharded run.
    expect_code(
        &grouser(
            tmp.path(),
            &["run", s(&study), "--out", s(&out), "--shard", "2/3"],
        ),
        0,
        "rerun shard 2",
    );
    expect_code(&merge(), 0, "merge");
    let single = tmp.join("single");
    expect_code(
        &grouser(tmp.path(), &["run", s(&study), "--out", s(&single)]),
        0,
        "unsharded",
    );
    assert_eq!(
        bytes(&out.join("samples.parquet")),
        bytes(&single.join("samples.parquet"))
    );
}

// ---------------------------------------------------------------------------------------
// 3. --fresh

#[test]
fn fresh_deletes_only_the_files_the_manifest_names() {
    let tmp = TempDir::new("fresh-safe");
    let a = study_copy(&tmp, "small.toml", |t| {
        t.replace(
            "local = true",
            "local = true\nregression = true\ndgsm = true",
        )
        .replace("kind = \"saltelli\"", "kind = \"latin-hypercube\"")
    });
    let b = study_copy(&tmp, "resume.toml", |t| t.replace("n = 32768", "n = 512"));
    let out = tmp.join("out");

    // No manifest: --fresh deletes nothing grouser cannot prove it wrote.
    fs::create_dir_all(out.join("chunks")).unwrap();
    fs::write(out.join("chunks/thesis.txt"), "years of work").unwrap();
    expect_code(
        &grouser(tmp.path(), &["run", s(&a), "--out", s(&out), "--fresh"]),
        0,
        "fresh without a manifest",
    );
    assert_eq!(
        fs::read_to_string(out.join("chunks/thesis.txt")).unwrap(),
        "years of work"
    );
    for f in ["dgsm.parquet", "regression.parquet", "local.parquet"] {
        assert!(out.join(f).exists(), "{f}");
    }
    fs::write(out.join("notes.parquet"), "mine").unwrap();

    // Another study: refused without --fresh; with it, the old study's outputs go.
    let refused = grouser(tmp.path(), &["run", s(&b), "--out", s(&out)]);
    expect_code(&refused, 1, "another study without --fresh");
    assert!(
        stderr(&refused).contains("rerun with --fresh"),
        "{}",
        stderr(&refused)
    );
    let f = grouser(
        tmp.path(),
        &["run", s(&b), "--out", s(&out), "--fresh", "--keep-chunks"],
    );
    expect_code(&f, 0, "another study with --fresh");
    for gone in [
        "dgsm.parquet",
        "regression.parquet",
        "local.parquet",
        "rankings.parquet",
    ] {
        assert!(
            !out.join(gone).exists(),
            "{gone} of the old study is left: {:?}",
            names(&out)
        );
    }
    assert_eq!(
        fs::read_to_string(out.join("chunks/thesis.txt")).unwrap(),
        "years of work"
    );
    assert_eq!(
        fs::read_to_string(out.join("notes.parquet")).unwrap(),
        "mine"
    );
    assert_eq!(
        metadata(&out.join("samples.parquet"), "grouser.seed").as_deref(),
        Some("7")
    );

    // The manifest lost: resumed with another --chunk, the chunks' records decide.
    let reference = bytes(&out.join("samples.parquet"));
    fs::remove_file(out.join("manifest.txt")).unwrap();
    let o = grouser(
        tmp.path(),
        &[
            "run",
            s(&b),
            "--out",
            s(&out),
            "--chunk",
            "100",
            "--keep-chunks",
        ],
    );
    expect_code(&o, 0, "resume without a manifest, another --chunk");
    assert!(
        stderr(&o).contains("with their chunk size 256"),
        "{}",
        stderr(&o)
    );
    let summary = String::from_utf8_lossy(&o.stdout);
    assert!(summary.contains("\n  512 resumed"), "{summary}");
    assert_eq!(bytes(&out.join("samples.parquet")), reference);
    // ... and another study's chunks without a manifest are neither mixed nor deleted.
    fs::remove_file(out.join("manifest.txt")).unwrap();
    let o = grouser(tmp.path(), &["run", s(&a), "--out", s(&out)]);
    expect_code(&o, 1, "foreign chunks without a manifest");
    assert!(
        stderr(&o).contains("move ") && stderr(&o).contains("away"),
        "{}",
        stderr(&o)
    );
    assert_eq!(chunk_count(&out.join("chunks")), 2);

    // Never through a link: a chunk folder that is a symbolic link is not emptied.
    let elsewhere = tmp.join("elsewhere");
    fs::rename(out.join("chunks"), &elsewhere).unwrap();
    std::os::unix::fs::symlink(&elsewhere, out.join("chunks")).unwrap();
    expect_code(
        &grouser(tmp.path(), &["run", s(&b), "--out", s(&out)]),
        0,
        "resume through a linked chunk folder",
    );
    let o = grouser(tmp.path(), &["run", s(&a), "--out", s(&out), "--fresh"]);
    expect_code(&o, 1, "--fresh through a link");
    assert!(stderr(&o).contains("symbolic link"), "{}", stderr(&o));
    assert_eq!(
        chunk_count(&elsewhere),
        2,
        "nothing deleted through the link"
    );
}

// ---------------------------------------------------------------------------------------
// 4. Planted links

#[test]
fn planted_links_are_never_written_through() {
    let tmp = TempDir::new("links");
    let study = root().join("tests/studies/small.toml");
    let out = tmp.join("out");
    fs::create_dir_all(&out).unwrap();
    let victim = tmp.join("victim.txt");
    fs::write(&victim, "precious").unwrap();
    for name in ["samples.parquet.tmp", "manifest.tmp", "local.parquet.tmp"] {
        std::os::unix::fs::symlink(&victim, out.join(name)).unwrap();
    }
    expect_code(
        &grouser(tmp.path(), &["run", s(&study), "--out", s(&out)]),
        0,
        "run beside planted links",
    );
    assert_eq!(fs::read_to_string(&victim).unwrap(), "precious");
    // A linked run.log is refused, not appended to.
    fs::remove_file(out.join("run.log")).unwrap();
    std::os::unix::fs::symlink(&victim, out.join("run.log")).unwrap();
    let o = grouser(tmp.path(), &["run", s(&study), "--out", s(&out), "--fresh"]);
    expect_code(&o, 1, "linked run.log");
    assert!(stderr(&o).contains("run.log"), "{}", stderr(&o));
    assert_eq!(fs::read_to_string(&victim).unwrap(), "precious");
}

// ---------------------------------------------------------------------------------------
// 5, 7, 14. Hostile command lines, manifests and paths

#[test]
fn hostile_command_lines_and_manifests_are_refused_without_a_panic() {
    let tmp = TempDir::new("hostile");
    let study = root().join("tests/studies/small.toml");
    let out = tmp.join("out");
    for (args, code, says) in [
        (vec!["--chunk", "0"], 2, "--chunk"),
        (vec!["--chunk", "2000000000"], 2, "--chunk"),
        (vec!["--threads", "5000"], 2, "--threads"),
        (vec!["--threads", "0"], 2, "--threads"),
        (vec!["--shard", "3/3"], 2, "K must be in 0..N"),
    ] {
        let mut a = vec!["run", s(&study), "--out", s(&out)];
        a.extend(args);
        let o = grouser(tmp.path(), &a);
        expect_code(&o, code, &a.join(" "));
        assert!(stderr(&o).contains(says), "{}", stderr(&o));
    }
    expect_code(
        &grouser(
            tmp.path(),
            &[
                "run",
                s(&study),
                "--out",
                s(&out),
                "--shard",
                "0/18446744073709551615",
            ],
        ),
        0,
        "a shard of an enormous split",
    );
    expect_code(
        &grouser(tmp.path(), &["run", s(&study), "--out", s(&out)]),
        0,
        "first run",
    );
    let manifest = out.join("manifest.txt");
    let good = fs::read_to_string(&manifest).unwrap();
    for (edit, says) in [
        (good.replace("chunk = 64", "chunk = 0"), ":5: `chunk = 0`"),
        (
            good.lines()
                .map(|l| {
                    if l.starts_with("study_hash") {
                        "study_hash = 27fd"
                    } else {
                        l
                    }
                })
                .collect::<Vec<_>>()
                .join("\n"),
            ":2: `study_hash = 27fd` is not a SHA-256",
        ),
        (
            good.replace("n_chunks = 24", "n_chunks = 7"),
            "does not match",
        ),
        (
            good.replace("outputs = ", "outputs = ../../etc/passwd "),
            "not a plain file name",
        ),
    ] {
        fs::write(&manifest, edit).unwrap();
        let o = grouser(tmp.path(), &["run", s(&study), "--out", s(&out)]);
        expect_code(&o, 1, says);
        assert!(
            stderr(&o).contains(says) && stderr(&o).contains("manifest.txt"),
            "{}",
            stderr(&o)
        );
        assert!(
            stderr(&o).contains("delete"),
            "a remedy that works: {}",
            stderr(&o)
        );
    }
    // The remedy the message gives works: the manifest is rebuilt from the records.
    fs::remove_file(&manifest).unwrap();
    expect_code(
        &grouser(tmp.path(), &["run", s(&study), "--out", s(&out)]),
        0,
        "after deleting the damaged manifest",
    );
    // --out naming a file (item 14), an empty --out.
    let file = tmp.join("afile");
    fs::write(&file, "x").unwrap();
    let o = grouser(tmp.path(), &["run", s(&study), "--out", s(&file)]);
    expect_code(&o, 2, "--out naming a file");
    assert!(
        stderr(&o).contains("it is a file, not a folder"),
        "{}",
        stderr(&o)
    );
    let o = grouser(tmp.path(), &["run", s(&study), "--out", ""]);
    expect_code(&o, 2, "empty --out");
}

// ---------------------------------------------------------------------------------------
// 8. Special and oversized files

#[test]
fn special_oversized_and_non_utf8_files_are_refused() {
    let tmp = TempDir::new("special");
    let fifo = tmp.join("study.fifo");
    let c = std::ffi::CString::new(s(&fifo)).unwrap();
    // SAFETY: mkfifo on a path this test owns.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0);
    let big = study_copy(&tmp, "small.toml", |t| {
        t + &format!("# {}\n", "x".repeat(2 << 20))
    });
    let latin1 = tmp.join("latin1.toml");
    let mut text = fs::read(root().join("tests/studies/small.toml")).unwrap();
    text.extend_from_slice(b"# caf\xe9\n");
    fs::write(&latin1, text).unwrap();
    for (path, says) in [
        (
            PathBuf::from("/dev/zero"),
            "it is a device, not a regular file",
        ),
        (
            fifo.clone(),
            "it is a FIFO (named pipe), not a regular file",
        ),
        (tmp.path().to_path_buf(), "it is a folder"),
        (big, "bytes, more than the 1048576 bytes"),
        (latin1, "it is not UTF-8 text (invalid byte at offset"),
    ] {
        let t = Instant::now();
        let o = grouser(tmp.path(), &["validate", s(&path)]);
        expect_code(&o, 2, &path.display().to_string());
        assert!(
            stderr(&o).contains(says) && stderr(&o).contains(s(&path)),
            "{}",
            stderr(&o)
        );
        assert!(!stderr(&o).contains("check the path"), "{}", stderr(&o));
        assert!(
            t.elapsed() < Duration::from_secs(10),
            "no hang on {}",
            path.display()
        );
    }
    // A parameter set that is a device.
    let st = study_copy(&tmp, "small.toml", |t| {
        t.replace("sets = [", "sets = [\"/dev/zero\", ")
    });
    let o = grouser(tmp.path(), &["validate", s(&st)]);
    expect_code(&o, 2, "a device as a set file");
    assert!(
        stderr(&o).contains("`base.sets`") && stderr(&o).contains("a device"),
        "{}",
        stderr(&o)
    );

    // The study text is in samples.parquet only; the other files carry its hash.
    let study = root().join("tests/studies/small.toml");
    let out = tmp.join("out");
    expect_code(
        &grouser(tmp.path(), &["run", s(&study), "--out", s(&out)]),
        0,
        "run",
    );
    let text = fs::read_to_string(&study).unwrap();
    assert_eq!(
        metadata(&out.join("samples.parquet"), "grouser.study_text"),
        Some(text)
    );
    let hash = metadata(&out.join("samples.parquet"), "grouser.study_hash");
    assert!(metadata(&out.join("local.parquet"), "grouser.study_text").is_none());
    assert_eq!(
        metadata(&out.join("local.parquet"), "grouser.study_hash"),
        hash
    );
}

// ---------------------------------------------------------------------------------------
// 9. External outputs for `analyze`

#[test]
fn analyze_names_the_file_and_column_of_bad_external_data() {
    let tmp = TempDir::new("external");
    let study = root().join("tests/studies/external.toml");
    let data = root().join("tests/data/external");
    let analyze = |f: &str, out: &str| {
        grouser(
            tmp.path(),
            &[
                "analyze",
                s(&study),
                "--outputs",
                s(&data.join(f)),
                "--out",
                out,
            ],
        )
    };
    for f in ["ok.parquet", "int32.parquet"] {
        let dir = f.trim_end_matches(".parquet");
        let o = analyze(f, dir);
        expect_code(&o, 0, f);
        assert!(tmp.join(dir).join("regression.parquet").exists());
    }
    for (f, says) in [
        ("decimal.parquet", "column `y` is Decimal(10, 3)"),
        ("string.parquet", "column `label` is Utf8"),
        (
            "float-sample.parquet",
            "column `sample` is Float64: it must be an integer column",
        ),
        ("int8.parquet", "column `y` is Int8"),
        ("timestamp.parquet", "column `y` is Timestamp"),
        ("huge.parquet", "overflow the variance"),
    ] {
        let o = analyze(f, "bad");
        expect_code(&o, 2, f);
        assert!(
            stderr(&o).contains(says) && stderr(&o).contains(f),
            "{}",
            stderr(&o)
        );
    }
    let o = analyze("all-nan.parquet", "nan");
    expect_code(&o, 3, "all outputs NaN");
    assert!(
        stderr(&o).contains("nothing could be analysed"),
        "{}",
        stderr(&o)
    );
    assert!(
        names(&tmp.join("nan"))
            .iter()
            .all(|n| !n.ends_with(".parquet"))
    );
    // 10: a missing design file is named.
    let o = grouser(
        tmp.path(),
        &[
            "analyze",
            s(&study),
            "--outputs",
            s(&data.join("ok.parquet")),
            "--design",
            "/missing/design.parquet",
        ],
    );
    expect_code(&o, 2, "missing --design");
    assert!(
        stderr(&o).contains("cannot read /missing/design.parquet"),
        "{}",
        stderr(&o)
    );
}

// ---------------------------------------------------------------------------------------
// 10. I/O errors name the operation and the path

#[test]
fn a_full_disk_names_the_file_being_written() {
    let tmp = TempDir::new("full");
    let study = root().join("tests/studies/small.toml");
    // A file-size limit of 8 or 16 KiB (dash counts 512-byte blocks, bash 1024) stands in for a full disk: writes fail with EFBIG
    // (SIGXFSZ ignored) once a file reaches it; the chunk files are 24 KiB.
    let limited_run = |out: &Path, extra: &str| {
        Command::new("sh")
            .arg("-c")
            .arg(format!(
                "trap '' XFSZ; ulimit -f 16; exec '{BIN}' run '{}' --out '{}' {extra}",
                s(&study),
                s(out)
            ))
            .current_dir(tmp.path())
            .output()
            .unwrap()
    };
    let out = tmp.join("out");
    let o = limited_run(&out, "--checkpoint-after 0");
    expect_code(&o, 1, "run with a file-size limit");
    let err = stderr(&o);
    assert!(
        err.contains("error: cannot write ") && err.contains(s(&out.join("chunks/chunk-"))),
        "{err}"
    );
    assert!(
        err.contains("File too large"),
        "the system's own error: {err}"
    );
    assert!(
        temp_files(&out.join("chunks")).is_empty(),
        "{:?}",
        names(&out.join("chunks"))
    );

    // Within the default checkpoint window no chunk is written: the final file is the
    // first to fill up, and it is named, its temporary file removed.
    let out = tmp.join("out-window");
    let o = limited_run(&out, "");
    expect_code(&o, 1, "run with a file-size limit, default checkpoints");
    let err = stderr(&o);
    assert!(
        err.contains("error: cannot write ")
            && err.contains("samples.parquet")
            && err.contains("File too large"),
        "{err}"
    );
    assert!(
        temp_files(&out).is_empty() && !out.join("samples.parquet").exists(),
        "{:?}",
        names(&out)
    );
}

// ---------------------------------------------------------------------------------------
// 11. One exit-code contract

#[test]
fn bad_input_exits_2_under_every_command() {
    let tmp = TempDir::new("contract");
    let bad_base = root().join("tests/bad_studies/46-base-point-invalid.toml");
    for cmd in ["validate", "run", "local", "sample"] {
        let o = grouser(tmp.path(), &[cmd, s(&bad_base)]);
        expect_code(&o, 2, &format!("{cmd} with an invalid base point"));
        assert!(
            stderr(&o).contains("the base point is invalid"),
            "{}",
            stderr(&o)
        );
    }
    assert!(
        names(tmp.path()).is_empty(),
        "nothing written: {:?}",
        names(tmp.path())
    );
    // Calibration data that is not UTF-8, or not the expected CSV.
    let csv = tmp.join("trials.csv");
    let study = tmp.join("cal.toml");
    let text = fs::read_to_string(root().join("studies/wong-calibrate-grouser.toml"))
        .unwrap()
        .replace("../data", s(&root().join("data")));
    let text = text
        .lines()
        .map(|l| {
            if l.starts_with("data = ") {
                format!("data = \"{}\"", s(&csv))
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    fs::write(&study, text).unwrap();
    for (content, says) in [
        (b"wheel,beta\xe9\n".to_vec(), "not UTF-8"),
        (b"a,b,c\n1,2,3\n".to_vec(), "unexpected header"),
    ] {
        fs::write(&csv, content).unwrap();
        let o = grouser(
            tmp.path(),
            &["calibrate", s(&study), "--out", s(&tmp.join("c"))],
        );
        expect_code(&o, 2, says);
        assert!(
            stderr(&o).contains(says) && stderr(&o).contains("trials.csv"),
            "{}",
            stderr(&o)
        );
    }
}

/// Item 14: a seed anywhere in 0..=2^64-1 validates, runs and is written back exactly
/// (seeds at and above 2^63 once failed with "expected a non-negative integer, found an
/// integer"); 2^64 is refused on its key.
#[test]
fn seeds_up_to_2_pow_64_minus_1_run_and_are_recorded_exactly() {
    let tmp = TempDir::new("seed64");
    for seed in ["9223372036854775808", "18446744073709551615"] {
        let study = study_copy(&tmp, "small.toml", |t| {
            t.replace("seed = 11", &format!("seed = {seed}"))
        });
        let out = tmp.join(&format!("out-{seed}"));
        let o = grouser(tmp.path(), &["run", s(&study), "--out", s(&out)]);
        expect_code(&o, 0, &format!("run with seed {seed}"));
        assert_eq!(
            metadata(&out.join("samples.parquet"), "grouser.seed").as_deref(),
            Some(seed)
        );
    }
    let study = study_copy(&tmp, "small.toml", |t| {
        t.replace("seed = 11", "seed = 18446744073709551616")
    });
    let o = grouser(tmp.path(), &["validate", s(&study)]);
    expect_code(&o, 2, "seed 2^64");
    assert!(stderr(&o).contains("seed"), "{}", stderr(&o));
}

// ---------------------------------------------------------------------------------------
// 12. SIGINT and SIGTERM

#[test]
fn sigint_and_sigterm_print_one_line_remove_temp_files_and_exit_130_143() {
    let tmp = TempDir::new("signals");
    let study = root().join("tests/studies/resume.toml");
    for (sig, code, name) in [
        (libc::SIGINT, 130, "SIGINT"),
        (libc::SIGTERM, 143, "SIGTERM"),
    ] {
        let out = tmp.join(name);
        let mut child = spawn_checkpointed_run(tmp.path(), &study, &out);
        wait_for(&mut child, name, || chunk_count(&out.join("chunks")) >= 2);
        // SAFETY: signalling the child this test spawned.
        assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
        let o = child.wait_with_output().unwrap();
        expect_code(&o, code, name);
        let err = stderr(&o);
        let lines: Vec<&str> = err.lines().filter(|l| l.contains("interrupted")).collect();
        assert_eq!(lines.len(), 1, "{err}");
        let l = lines[0];
        assert!(
            l.starts_with(&format!("interrupted by {name}: "))
                && l.contains(" of 128 chunks committed in "),
            "{l}"
        );
        assert!(temp_files(&out).is_empty() && temp_files(&out.join("chunks")).is_empty());
        assert!(!out.join("grouser.lock").exists());
        // The printed command resumes.
        let cmd = l.split("resume with: ").nth(1).expect("resume command");
        let args: Vec<&str> = cmd.split_whitespace().skip(1).collect();
        let r = grouser(tmp.path(), &args);
        expect_code(&r, 0, "the printed resume command");
        let summary = String::from_utf8_lossy(&r.stdout);
        assert!(
            summary.contains(" resumed from checkpoints") && !summary.contains("\n  0 resumed"),
            "{summary}"
        );
    }
}

/// Checkpoints by cost: a store told to wait writes nothing for the chunks of that
/// window (the run writes those rows once, into its final files), and every chunk after
/// it, or at once without the wait; the chunks left out are recomputed by a resume.
#[test]
fn chunks_completed_in_the_checkpoint_window_are_not_written() {
    use grouser::runner::ChunkStore;
    use std::time::Duration;
    let tmp = TempDir::new("checkpoint-after");
    let study = grouser::study::load(&root().join("tests/studies/resume.toml")).unwrap();
    let model = study.model.build();
    let design = study.build_design().unwrap();
    let plan = grouser::runner::Plan::new(design.len(), study.run.chunk, None);
    let chunk = |c: u64| {
        grouser::runner::evaluate_chunk(&study, model.as_ref(), design.as_ref(), c, plan.rows_of(c))
    };
    let dir = tmp.join("chunks");
    std::fs::create_dir_all(&dir).unwrap();
    let open = || {
        let (store, damaged) = grouser::output::ParquetChunkStore::open(
            dir.clone(),
            &study,
            model.as_ref(),
            plan.clone(),
        )
        .unwrap();
        assert!(damaged.is_empty());
        store
    };

    let mut store = open();
    store.checkpoint_after(Duration::from_secs(3600));
    for c in 0..3 {
        store.commit(&chunk(c)).unwrap();
    }
    store.flush().unwrap();
    assert_eq!(chunk_count(&dir), 0, "{:?}", names(&dir));
    assert!(open().committed().unwrap().is_empty());

    // A window that has passed: every chunk from then on.
    let mut store = open();
    store.checkpoint_after(Duration::from_millis(1));
    std::thread::sleep(Duration::from_millis(5));
    store.commit(&chunk(1)).unwrap();
    store.flush().unwrap();
    // No window (the default, and a shard's or --keep-chunks' policy).
    let store = open();
    store.commit(&chunk(2)).unwrap();
    store.flush().unwrap();
    assert_eq!(
        open().committed().unwrap().into_iter().collect::<Vec<_>>(),
        vec![1, 2]
    );
}

// ---------------------------------------------------------------------------------------
// Standing check: kill at random moments, also after a damaged chunk

/// A small xorshift generator: the test's moments come from a seed it prints.
struct Moments(u64);
impl Moments {
    fn next_f64(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[test]
fn killed_at_random_moments_the_run_resumes_to_identical_bytes() {
    let tmp = TempDir::new("kill-random");
    let study = root().join("tests/studies/kill.toml");
    let reference = tmp.join("reference");
    let t0 = Instant::now();
    expect_code(
        &grouser(tmp.path(), &["run", s(&study), "--out", s(&reference)]),
        0,
        "reference run",
    );
    let full = t0.elapsed();
    let seed = std::env::var("GROUSER_KILL_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .as_nanos() as u64
                | 1
        });
    eprintln!("kill moments: GROUSER_KILL_SEED={seed} (a full run takes {full:?})");
    let mut rng = Moments(seed);
    let outputs: Vec<String> = names(&reference)
        .into_iter()
        .filter(|n| n.ends_with(".parquet"))
        .collect();
    assert!(outputs.len() >= 6, "{outputs:?}");
    let mut kills = 0;
    for chain in 0..2 {
        let out = tmp.join(&format!("chain-{chain}"));
        // Six kills per chain; each restart resumes, so later kills land in the assembly
        // and the analyses (a restart after the chunks are done redoes both).
        let mut chain_kills = 0;
        // After a run that finished, the next starts over (--fresh): a rerun of a
        // finished run only says so.
        let mut finished = false;
        for k in 0..40 {
            if chain_kills == 6 {
                break;
            }
            // Every chunk checkpointed: the kills test the resume from checkpoints.
            let mut args = vec![
                "run",
                s(&study),
                "--out",
                s(&out),
                "--checkpoint-after",
                "0",
            ];
            if finished {
                args.push("--fresh");
            }
            let mut child = spawn_run(tmp.path(), &args);
            let delay = full.mul_f64(1.2 * rng.next_f64());
            std::thread::sleep(delay);
            let _ = child.kill();
            let st = child.wait().unwrap();
            use std::os::unix::process::ExitStatusExt;
            if st.signal() == Some(9) {
                kills += 1;
                chain_kills += 1;
                finished = false;
            } else {
                assert!(st.success(), "chain {chain} kill {k}: {st}");
                finished = true;
            }
            if chain == 1 && chain_kills == 2 {
                // A damaged chunk before the next resume.
                let ch = out.join("chunks");
                if let Some(f) = names(&ch).into_iter().find(|n| n.ends_with(".parquet")) {
                    garble(&ch.join(f), 2000);
                }
            }
        }
        let o = grouser(tmp.path(), &["run", s(&study), "--out", s(&out)]);
        expect_code(&o, 0, "final resume");
        for f in &outputs {
            assert!(
                bytes(&out.join(f)) == bytes(&reference.join(f)),
                "{f} differs after kills (GROUSER_KILL_SEED={seed})"
            );
        }
        assert!(temp_files(&out).is_empty(), "{:?}", names(&out));
    }
    assert!(
        kills >= 10,
        "only {kills} runs were killed before they finished"
    );
}
