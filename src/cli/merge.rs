//! `grouser merge`: check that a set of shard folders is one complete sharded run of one
//! study (every chunk present exactly once, in the shard it belongs to, with a commit
//! record of this study), then assemble the final files from their chunks (which verifies
//! every chunk's bytes against its record).

use super::common::{Fail, append_run_log, check_out, hostname, load, lock_folder};
use super::run::finish_outputs;
use grouser::output::assembly::Assembly;
use grouser::output::checkpoint::{self, Expected};
use grouser::output::{self, Manifest, files};
use grouser::runner::Plan;
use std::path::{Path, PathBuf};

fn short(h: &str) -> &str {
    h.get(..12).unwrap_or(h)
}

pub(super) fn cmd_merge(out: &Path, dirs: &[PathBuf]) -> Result<u8, Fail> {
    check_out(out, "--out")?;
    // Collect shard folders: given directly, or inside a parent folder.
    let mut shard_dirs: Vec<PathBuf> = Vec::new();
    for d in dirs {
        if d.join("manifest.txt").exists() {
            shard_dirs.push(d.clone());
        } else if let Ok(rd) = std::fs::read_dir(d) {
            let mut sub: Vec<PathBuf> = rd
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.join("manifest.txt").exists())
                .collect();
            sub.sort();
            shard_dirs.extend(sub);
        } else {
            return Err(Fail(
                2,
                format!(
                    "error: {} is not a shard folder (no manifest.txt) and not a folder of shards",
                    d.display()
                ),
            ));
        }
    }
    if shard_dirs.is_empty() {
        return Err(Fail(
            2,
            "error: no shard folders found: pass OUT/shards or the shard-K-of-N folders".into(),
        ));
    }
    let manifests: Vec<(PathBuf, Manifest)> = shard_dirs
        .iter()
        .map(|d| Ok((d.clone(), Manifest::read(&d.join("manifest.txt"))?)))
        .collect::<Result<_, std::io::Error>>()?;
    // A shard still being run holds its folder's lock: merging it now would mix.
    let _shard_locks = shard_dirs
        .iter()
        .map(|d| grouser::output::lock::acquire(d, "grouser merge (checking the shard)"))
        .collect::<Result<Vec<_>, _>>()?;
    let first = &manifests[0].1;
    let n = first.shard.map(|s| s.1).ok_or_else(|| {
        Fail(
            2,
            format!(
                "error: {} is not a shard (no --shard in its manifest)",
                manifests[0].0.display()
            ),
        )
    })?;
    for (d, m) in &manifests {
        if m.study_hash != first.study_hash
            || m.shard.map(|s| s.1) != Some(n)
            || m.chunk != first.chunk
            || m.total_rows != first.total_rows
        {
            return Err(Fail(
                1,
                format!(
                    "error: {} comes from a different study, shard count or chunk size than {}: merge only shards of one `grouser run --shard K/{n} --chunk {}`",
                    d.display(),
                    manifests[0].0.display(),
                    first.chunk
                ),
            ));
        }
    }
    // The folder the shards were run into (`ROOT/shards/shard-K-of-N`): reruns go there.
    let shard_root = manifests[0]
        .0
        .parent()
        .and_then(|p| p.parent())
        .map(Path::to_path_buf)
        .unwrap_or_else(|| out.to_path_buf());
    for (i, (d, m)) in manifests.iter().enumerate() {
        if let Some((e, _)) = manifests[..i].iter().find(|(_, o)| o.shard == m.shard) {
            let (k, n) = m.shard.expect("checked above");
            return Err(Fail::runtime(format!(
                "shard {k}/{n} appears twice, in {} and in {}: merge each shard once",
                e.display(),
                d.display()
            )));
        }
    }
    let study = load(&first.study_file)?;
    if study.hash != first.study_hash {
        return Err(Fail(
            1,
            format!(
                "error: the study file {} changed since the shards ran: restore it, or rerun the shards",
                first.study_file.display()
            ),
        ));
    }
    let mut missing = Vec::new();
    for k in 0..n {
        let found = manifests.iter().find(|(_, m)| m.shard == Some((k, n)));
        let complete = found.is_some_and(|(d, m)| {
            let plan = Plan::new(m.total_rows, m.chunk, Some((k, n)));
            d.join("shard.done").exists()
                && output::committed_chunks(&d.join("chunks"))
                    .map(|c| plan.chunks.clone().all(|i| c.contains(&i)))
                    .unwrap_or(false)
        });
        if !complete {
            missing.push(k);
        }
    }
    if !missing.is_empty() {
        let list = missing
            .iter()
            .map(|k| format!("{k}/{n}"))
            .collect::<Vec<_>>()
            .join(", ");
        let cmds = missing
            .iter()
            .map(|k| {
                format!(
                    "  grouser run {} --out {} --shard {k}/{n} --chunk {}",
                    first.study_file.display(),
                    shard_root.display(),
                    first.chunk
                )
            })
            .collect::<Vec<_>>()
            .join("\n");
        let array = missing
            .iter()
            .map(|k| k.to_string())
            .collect::<Vec<_>>()
            .join(",");
        return Err(Fail(
            1,
            format!(
                "error: cannot merge: {} of {n} shards missing or incomplete: {list}\nrerun only those:\n{cmds}\nor on Slurm: scripts/slurm/submit.sh {} {n} --out {} --chunk {} --only {array}",
                missing.len(),
                first.study_file.display(),
                shard_root.display(),
                first.chunk
            ),
        ));
    }
    // Every chunk file must be in the shard it belongs to, once, with a record of this
    // study: a chunk copied from another shard or another study is refused.
    let traj = !study.run.trajectory_times.is_empty();
    for (d, m) in &manifests {
        let (k, n) = m.shard.expect("checked above");
        let plan = Plan::new(m.total_rows, m.chunk, Some((k, n)));
        let chunks = d.join("chunks");
        for c in checkpoint::chunk_indices(&chunks)? {
            if !plan.chunks.contains(&c) {
                return Err(Fail::runtime(format!(
                    "{} holds chunk {c}, which belongs to another shard than {k}/{n} (a duplicated or copied chunk): remove {} from it",
                    chunks.display(),
                    checkpoint::chunk_path(&chunks, c).display()
                )));
            }
            let want = Expected {
                rows: plan.rows_of(c),
                chunk_size: m.chunk,
                study_hash: &study.hash,
                traj,
            };
            if let Err(why) = checkpoint::check_record(&chunks, c, &want) {
                return Err(Fail::runtime(format!(
                    "chunk {c} ({}) of shard {k}/{n} cannot be merged: {why}; rerun that shard (it moves the chunk aside and recomputes it):\n  grouser run {} --out {} --shard {k}/{n} --chunk {}",
                    checkpoint::chunk_path(&chunks, c).display(),
                    first.study_file.display(),
                    shard_root.display(),
                    first.chunk
                )));
            }
        }
    }
    let _lock = lock_folder(out)?;
    let model = study.model.build();
    let chunk_dirs: Vec<PathBuf> = manifests.iter().map(|(d, _)| d.join("chunks")).collect();
    let plan = Plan::new(first.total_rows, first.chunk, None);
    let out_manifest = out.join("manifest.txt");
    let mut manifest = Manifest {
        study_hash: study.hash.clone(),
        study_file: first.study_file.clone(),
        total_rows: first.total_rows,
        chunk: first.chunk,
        n_chunks: first.n_chunks,
        shard: None,
        outputs: Vec::new(),
        finished: false,
    };
    if std::fs::symlink_metadata(&out_manifest).is_ok() {
        match Manifest::read(&out_manifest) {
            Ok(m) if m.study_hash == study.hash => manifest.outputs = m.outputs,
            Ok(m) => {
                return Err(Fail::runtime(format!(
                    "{} holds the results of another study (study hash {}): merge into another --out, or run `grouser run --fresh` there first",
                    out.display(),
                    short(&m.study_hash)
                )));
            }
            Err(e) => return Err(Fail::runtime(e)),
        }
    }
    manifest.write(&out_manifest)?;
    let progress = super::progress::Progress::new();
    let design = study.build_design().map_err(|e| {
        Fail::input(format!(
            "{}: the design cannot be built: {e}",
            first.study_file.display()
        ))
    })?;
    let tally = if plan.n_chunks > 0 {
        progress.phase(&format!(
            "assembling samples.parquet ({} rows)",
            plan.total_rows
        ));
        files::create_dir_all(out)?;
        for name in ["samples.parquet", "trajectories.parquet"]
            .into_iter()
            .take(if traj { 2 } else { 1 })
        {
            if !manifest.outputs.iter().any(|n| n == name) {
                manifest.outputs.push(name.to_string());
            }
        }
        manifest.write(&out_manifest)?;
        // Every chunk comes from the shards' checkpoint files, verified as it is read.
        let assembly = Assembly::create(
            &study,
            model.as_ref(),
            design.as_ref(),
            &plan,
            out,
            chunk_dirs,
            plan.chunks.clone().collect(),
            rayon::current_num_threads(),
        )?;
        assembly.finish()?
    } else {
        Default::default()
    };
    finish_outputs(
        &study,
        model.as_ref(),
        out,
        &plan,
        &mut manifest,
        &progress,
        &tally.implausible,
    )?;
    manifest.finished = true;
    manifest.write(&out_manifest)?;
    append_run_log(
        out,
        &format!(
            "merge study={} hash={} shards={n} host={}",
            study.name,
            short(&study.hash),
            hostname()
        ),
    )?;
    println!("merged {n} shards of {} into {}", study.name, out.display());
    Ok(0)
}
