//! `grouser merge`: check that a set of shard folders is one complete sharded run, then
//! assemble the final files from their chunks.

use super::common::{Fail, append_run_log, hostname, load};
use super::run::finish_outputs;
use grouser::output::{self, Manifest};
use grouser::runner::Plan;
use std::path::{Path, PathBuf};

pub(super) fn cmd_merge(out: &Path, dirs: &[PathBuf]) -> Result<u8, Fail> {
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
    let model = study.model.build();
    let chunk_dirs: Vec<PathBuf> = manifests.iter().map(|(d, _)| d.join("chunks")).collect();
    finish_outputs(
        &study,
        model.as_ref(),
        out,
        &chunk_dirs,
        first.n_chunks,
        first.total_rows,
    )?;
    append_run_log(
        out,
        &format!(
            "merge study={} hash={} shards={n} host={}",
            study.name,
            &study.hash[..12],
            hostname()
        ),
    )?;
    eprintln!("merged {n} shards of {} into {}", study.name, out.display());
    Ok(0)
}
