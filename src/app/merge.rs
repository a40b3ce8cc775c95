//! `duffsweep merge`: the shards of one sweep (`sweep --shard I/N`, e.g. the tasks of a Slurm
//! job array) joined into the CSV the whole sweep would have written, byte for byte, or into
//! Parquet, with the whole sweep's sidecar. Every shard must be there exactly once, with the
//! same rows hash (the same sweep), written by the same build (`output::meta::BUILD_ID`) and
//! with its file as its sidecar describes it; otherwise the missing shards and the command that
//! reruns them are named (bad input, exit 2, no output).

use crate::app::cli::MergeArgs;
use crate::app::rows::columns;
use crate::error::{Error, Result};
use crate::output::meta::sidecar_path as sidecar;
use crate::output::tabular::{TableFormat, TableReader, TableSink};
use std::path::{Path, PathBuf};

/// One shard: its CSV and what its sidecar says of it.
struct Part {
    csv: PathBuf,
    index: usize,
    count: usize,
    first_row: usize,
    rows: usize,
    total_rows: usize,
    rows_hash: String,
    /// The build that wrote it (`output::meta::BUILD_ID`; "unrecorded" before builds were).
    build: String,
    command: Vec<String>,
    /// Its whole sidecar, for the merged file's.
    meta: serde_json::Value,
}

fn bad(what: impl ToString, why: impl ToString) -> Error {
    Error::invalid("merge", what, why)
}

/// The files given: files as they are, a folder's `*.csv` and `*.parquet` files that have a
/// shard sidecar.
fn shard_files(inputs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let mut v: Vec<PathBuf> = std::fs::read_dir(p)
                .map_err(|e| bad(p.display(), format!("cannot be read ({e})")))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| {
                    f.extension().is_some_and(|x| x == "csv" || x == "parquet") && is_shard(f)
                })
                .collect();
            v.sort();
            out.extend(v);
        } else {
            out.push(p.clone());
        }
    }
    if out.is_empty() {
        return Err(bad(
            inputs
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(" "),
            "holds no shard CSV (files written by sweep --shard, with their .json sidecars)",
        ));
    }
    Ok(out)
}

/// A CSV whose sidecar records a shard (a folder may hold other sweeps too).
fn is_shard(csv: &Path) -> bool {
    std::fs::read_to_string(sidecar(csv))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .is_some_and(|v| v["shard"]["index"].is_u64())
}

fn read_part(csv: &Path) -> Result<Part> {
    let side = sidecar(csv);
    let text = std::fs::read_to_string(&side).map_err(|e| {
        bad(
            csv.display(),
            format!("has no readable sidecar {} ({e})", side.display()),
        )
    })?;
    let v: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| bad(side.display(), format!("is not JSON ({e})")))?;
    crate::output::meta::check_sidecar("merge", csv)?;
    let s = &v["shard"];
    let num = |k: &str| {
        s[k].as_u64().map(|x| x as usize).ok_or_else(|| {
            bad(
                side.display(),
                "records no shard (write the parts with sweep --shard I/N)",
            )
        })
    };
    Ok(Part {
        csv: csv.to_path_buf(),
        index: num("index")?,
        count: num("count")?,
        first_row: num("first_row")?,
        rows: num("rows")?,
        total_rows: num("total_rows")?,
        rows_hash: s["rows_hash"].as_str().unwrap_or("").to_string(),
        build: v["build"].as_str().unwrap_or(UNRECORDED).to_string(),
        command: s["command"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|x| x.as_str().map(str::to_string))
                    .collect()
            })
            .unwrap_or_default(),
        meta: v.clone(),
    })
}

/// The merged file's sidecar: the first shard's, made the whole sweep's. No `shard` (so a
/// folder merged again does not take the merged file for a shard); the configuration's output
/// and format the merged file's; the rows and status counts of all shards; a new run id; the
/// device where every shard names the same one; and under `merged` each shard's file, print,
/// device, wall time and sections file, and the merge's own wall time (its sections are not
/// merged: `config.sections_out` is null). Without the merged file's print (`csv`), added
/// where it is known: the copy in a Parquet file's own metadata has none.
fn merged_meta(parts: &[Part], out: &Path, format: TableFormat, wall_s: f64) -> serde_json::Value {
    use serde_json::{json, Value};
    let mut m = parts[0].meta.clone();
    let total: usize = parts.iter().map(|p| p.rows).sum();
    let mut counts = serde_json::Map::new();
    for p in parts {
        if let Some(c) = p.meta["status_counts"].as_object() {
            for (k, n) in c {
                let sum = counts.get(k).and_then(Value::as_u64).unwrap_or(0);
                counts.insert(k.clone(), json!(sum + n.as_u64().unwrap_or(0)));
            }
        }
    }
    let same_device = parts
        .iter()
        .all(|p| p.meta["device"] == parts[0].meta["device"]);
    let shards: Vec<Value> = parts
        .iter()
        .map(|p| {
            json!({
                "index": p.index,
                "file": p.csv.display().to_string(),
                "first_row": p.first_row,
                "rows": p.rows,
                "csv": p.meta["csv"],
                "device": p.meta["device"],
                "wall_time_s": p.meta["wall_time_s"],
                "run_id": p.meta["run_id"],
                "sections_file": p.meta["sections_file"],
                "sections_csv": p.meta["sections_csv"],
            })
        })
        .collect();
    if let Some(o) = m.as_object_mut() {
        for k in [
            "shard",
            "csv",
            "sections_file",
            "sections_csv",
            "wall_time_s",
        ] {
            o.remove(k);
        }
        if let Some(c) = o.get_mut("config").and_then(Value::as_object_mut) {
            c.insert("shard".into(), Value::Null);
            c.insert("meta".into(), Value::Null);
            c.insert("sections_out".into(), Value::Null);
            c.insert("output".into(), json!(out.display().to_string()));
            c.insert("format".into(), json!(format.extension()));
        }
        o.insert("n_trajectories".into(), json!(total));
        o.insert("status_counts".into(), Value::Object(counts));
        o.insert("run_id".into(), json!(crate::app::sweep::run_id()));
        if !same_device {
            o.remove("device");
        }
        o.insert(
            "merged".into(),
            json!({ "shards": shards, "merge_wall_time_s": wall_s }),
        );
    }
    m
}

/// A shell word, quoted where it needs it.
fn shell_word(w: &str) -> String {
    if !w.is_empty()
        && w.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./:=,+".contains(c))
    {
        w.to_string()
    } else {
        format!("'{}'", w.replace('\'', "'\\''"))
    }
}

/// An output path of shard `index` made a path of shard `$i`: the index's last occurrence in
/// the file name replaced (`part-0.csv` → `part-$i.csv`), else `.$i` before the extension.
fn per_shard_path(path: &str, index: usize) -> String {
    let (dir, name) = match path.rfind('/') {
        Some(k) => (&path[..=k], &path[k + 1..]),
        None => ("", path),
    };
    let idx = index.to_string();
    let name = match name.rfind(&idx) {
        Some(k) => format!("{}$i{}", &name[..k], &name[k + idx.len()..]),
        None => match name.rfind('.') {
            Some(k) => format!("{}.$i{}", &name[..k], &name[k..]),
            None => format!("{name}.$i"),
        },
    };
    format!(
        "\"{}{}\"",
        dir.replace('"', "\\\""),
        name.replace('"', "\\\"")
    )
}

/// The command that reruns the `missing` shards: the recorded command (of shard `index`) with
/// its shard and its output paths made per shard.
fn rerun(command: &[String], index: usize, missing: &[usize], count: usize) -> String {
    let mut words: Vec<String> = Vec::new();
    let mut skip = false;
    let mut path_next = false;
    for w in command.iter().skip(1) {
        if skip {
            skip = false;
            continue;
        }
        if path_next {
            path_next = false;
            words.push(per_shard_path(w, index));
            continue;
        }
        if ["-o", "--output", "--meta", "--checkpoint", "--sections-out"].contains(&w.as_str()) {
            path_next = true;
            words.push(w.clone());
            continue;
        }
        // A resumed shard's checkpoint is gone (or another shard's): the rerun starts afresh.
        if w == "--shard" || w == "--shard-count" || w == "--resume" {
            skip = true;
            continue;
        }
        if ["--shard=", "--shard-count=", "--resume="]
            .iter()
            .any(|p| w.starts_with(p))
            || w == "--shard-from-env"
        {
            continue;
        }
        words.push(shell_word(w));
    }
    let list: Vec<String> = missing.iter().map(|i| i.to_string()).collect();
    format!(
        "for i in {}; do duffsweep {} --shard $i/{count}; done",
        list.join(" "),
        words.join(" ")
    )
}

/// Every shard from one build: the kernels of two builds may differ in their rows' last digits,
/// and a merge of both would equal neither build's whole sweep. Otherwise the shards outside the
/// largest group of a recorded build (on a tie, the group with the lowest shard), and the
/// `missing` ones, are named with the one command that reruns them. Shards from before build
/// ids ("unrecorded") are never the group kept: their build cannot be named.
fn one_build(parts: &[Part], count: usize, missing: &[usize]) -> Result<()> {
    let mut builds: Vec<(&str, Vec<usize>)> = Vec::new();
    for p in parts {
        match builds.iter_mut().find(|(b, _)| *b == p.build) {
            Some((_, v)) => v.push(p.index),
            None => builds.push((&p.build, vec![p.index])),
        }
    }
    if builds.len() < 2 {
        return Ok(());
    }
    let keep = (0..builds.len())
        .filter(|&i| builds[i].0 != UNRECORDED)
        .max_by_key(|&i| (builds[i].1.len(), std::cmp::Reverse(i)))
        .unwrap_or(0);
    let list = |v: &[usize]| {
        v.iter()
            .map(|i| i.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let groups: Vec<String> = builds
        .iter()
        .map(|(b, v)| format!("shard(s) {} by build {b}", list(v)))
        .collect();
    let mut redo: Vec<usize> = builds
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != keep)
        .flat_map(|(_, (_, v))| v.iter().copied())
        .chain(missing.iter().copied())
        .collect();
    redo.sort();
    let model = parts
        .iter()
        .find(|p| p.build == builds[keep].0)
        .unwrap_or(&parts[0]);
    Err(bad(
        "the shards",
        format!(
            "were written by {} builds ({}; the rows of two builds may differ in their last digits); rerun shard(s) {} with build {} (`duffsweep --version` names a binary's build): {}",
            builds.len(),
            groups.join("; "),
            list(&redo),
            builds[keep].0,
            rerun(&model.command, model.index, &redo, count)
        ),
    ))
}

/// The build of a shard whose sidecar records none (written before build ids).
const UNRECORDED: &str = "unrecorded";

/// `duffsweep merge`.
pub fn run(a: &MergeArgs) -> Result<()> {
    let t0 = std::time::Instant::now();
    let files = shard_files(&a.inputs)?;
    // The merged file and its sidecar must be neither a shard nor a shard's sidecar.
    if let Some(out) = a.output.as_deref() {
        let sides: Vec<PathBuf> = files.iter().map(|f| sidecar(f)).collect();
        let ins: Vec<(&str, &Path)> = files
            .iter()
            .chain(&sides)
            .map(|f| ("merge", f.as_path()))
            .collect();
        let out_side = sidecar(out);
        crate::output::paths::check_outputs(
            &[("--output", out), ("--output's sidecar", &out_side)],
            &ins,
        )?;
    }
    let mut parts: Vec<Part> = files.iter().map(|f| read_part(f)).collect::<Result<_>>()?;
    parts.sort_by_key(|p| p.index);
    let first = &parts[0];
    let (count, hash, total) = (first.count, first.rows_hash.clone(), first.total_rows);
    for p in &parts {
        if p.count != count && p.rows_hash == hash {
            return Err(bad(
                p.csv.display(),
                format!(
                    "is shard {} of {}, but {} is of {count}: the sweep was split in two ways; merge one split",
                    p.index,
                    p.count,
                    first.csv.display()
                ),
            ));
        }
        if p.count != count || p.rows_hash != hash || p.total_rows != total {
            return Err(bad(
                p.csv.display(),
                format!(
                    "is a shard of another sweep than {} (shards {} and {}, rows hash {} and {})",
                    first.csv.display(),
                    p.count,
                    count,
                    p.rows_hash,
                    hash
                ),
            ));
        }
    }
    for w in parts.windows(2) {
        if w[0].index == w[1].index {
            return Err(bad(
                w[1].csv.display(),
                format!(
                    "is shard {} again (also {})",
                    w[1].index,
                    w[0].csv.display()
                ),
            ));
        }
    }
    let missing: Vec<usize> = (0..count)
        .filter(|i| !parts.iter().any(|p| p.index == *i))
        .collect();
    one_build(&parts, count, &missing)?;
    if !missing.is_empty() {
        return Err(bad(
            a.inputs
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(" "),
            format!(
                "lacks shard(s) {} of {count}; rerun them with: {}",
                missing
                    .iter()
                    .map(|i| i.to_string())
                    .collect::<Vec<_>>()
                    .join(", "),
                rerun(&first.command, first.index, &missing, count)
            ),
        ));
    }
    let format = TableFormat::resolve(a.format, a.output.as_deref());
    let mut sink: Option<TableSink> = None;
    let mut first_header: Option<csv::StringRecord> = None;
    let mut next_row = 0usize;
    for p in &parts {
        if p.first_row != next_row {
            return Err(bad(
                p.csv.display(),
                format!("starts at row {}, expected {next_row}", p.first_row),
            ));
        }
        let mut r = TableReader::open(&p.csv).map_err(|e| bad(p.csv.display(), e))?;
        let h = r.headers().clone();
        if h.get(0) != Some("row") {
            return Err(bad(p.csv.display(), "has no first column 'row'"));
        }
        let names: Vec<&str> = h.iter().skip(1).collect();
        match &first_header {
            Some(f) if *f != h => {
                return Err(bad(
                    p.csv.display(),
                    format!(
                        "has other columns than {} (a shard of another sweep)",
                        parts[0].csv.display()
                    ),
                ))
            }
            Some(_) => {}
            None => first_header = Some(h.clone()),
        }
        let out = match &mut sink {
            Some(s) => s,
            None => sink.insert(TableSink::new(
                format,
                &columns(&names),
                a.output.as_deref(),
            )?),
        };
        let mut n = 0usize;
        for rec in r.records() {
            let rec = rec.map_err(|e| bad(p.csv.display(), e))?;
            let row: Option<usize> = rec.get(0).and_then(|x| x.parse().ok());
            if row != Some(next_row) {
                return Err(bad(
                    p.csv.display(),
                    format!(
                        "has row {:?} where row {next_row} belongs",
                        rec.get(0).unwrap_or("")
                    ),
                ));
            }
            for (k, cell) in rec.iter().skip(1).enumerate() {
                out.cell(cell).map_err(|e| {
                    bad(
                        p.csv.display(),
                        format!(
                            "row {next_row}, column {}: {e}",
                            names.get(k).unwrap_or(&"?")
                        ),
                    )
                })?;
            }
            out.end_row()?;
            next_row += 1;
            n += 1;
        }
        if n != p.rows {
            return Err(bad(
                p.csv.display(),
                format!("holds {n} rows, its sidecar says {}", p.rows),
            ));
        }
    }
    if next_row != total {
        return Err(bad(
            "the shards",
            format!("hold {next_row} rows of the sweep's {total}"),
        ));
    }
    let sink = sink.expect("at least one shard");
    let Some(out) = a.output.as_deref() else {
        sink.finish(&[])?;
        return Ok(());
    };
    // As a sweep's: the sidecar's copy in a Parquet file's own metadata, then the sidecar.
    let mut meta = merged_meta(&parts, out, format, t0.elapsed().as_secs_f64());
    let embedded = serde_json::to_string(&meta).unwrap_or_default();
    let (bytes, h) = sink.finish(&[(crate::app::sweep::PARQUET_META_KEY, embedded)])?;
    if let Some(o) = meta.as_object_mut() {
        let print = serde_json::json!({ "bytes": bytes, "xxh64": format!("{h:016x}") });
        o.insert("csv".into(), print);
    }
    crate::output::meta::write_json(&sidecar(out), &meta)
}

#[cfg(test)]
mod tests {
    use super::rerun;

    /// The rerun command makes every output path a shard's own (`-o`, `--meta`,
    /// `--checkpoint`, `--sections-out`), drops the shard and a resume, and quotes what needs it.
    #[test]
    fn the_rerun_command_gives_each_shard_its_own_paths() {
        let cmd: Vec<String> = [
            "duffsweep",
            "sweep",
            "--phi0",
            "0.5 0.6",
            "--shard",
            "1/4",
            "-o",
            "out/part-1.csv",
            "--sections",
            "8",
            "--sections-out",
            "sec-1.csv",
            "--resume",
            "ck-1",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        assert_eq!(
            rerun(&cmd, 1, &[0, 2], 4),
            "for i in 0 2; do duffsweep sweep --phi0 '0.5 0.6' -o \"out/part-$i.csv\" --sections 8 \
             --sections-out \"sec-$i.csv\" --shard $i/4; done"
        );
        let ck: Vec<String> = ["duffsweep", "sweep", "--checkpoint", "c.ck", "--shard=2/3"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert_eq!(
            rerun(&ck, 2, &[1], 3),
            "for i in 1; do duffsweep sweep --checkpoint \"c.$i.ck\" --shard $i/3; done"
        );
    }
}
