//! `duffsweep merge`: the shards of one sweep (`sweep --shard I/N`, e.g. the tasks of a Slurm
//! job array) joined into the CSV the whole sweep would have written, byte for byte, or into
//! Parquet, with the whole sweep's sidecar; their sections files (`--sections`) likewise into
//! the whole sweep's sections file. Every shard must be there exactly once, with the
//! same rows hash (the same sweep), written by the same build (`output::meta::BUILD_ID`) and
//! with its files as its sidecar describes them; otherwise the missing shards and the command
//! that reruns them are named (bad input, exit 2, no output).

use crate::app::cli::MergeArgs;
use crate::app::rows::{columns, SECTION_COLUMNS};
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
        } else if sidecar(p).exists() || !is_sections_file(p) {
            // A shard's sections file (given with its rows, e.g. by a shell glob) is joined
            // through its shard's sidecar.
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
            "holds no shard CSV (files written by sweep --shard, with their .json sidecars; sections files are joined through their shards' rows files)",
        ));
    }
    Ok(out)
}

/// A file whose columns are a sections file's (`row`, `k`, `t`, `x`, `v`, `x2`, `v2`).
fn is_sections_file(f: &Path) -> bool {
    TableReader::open(f).is_ok_and(|r| r.headers().iter().eq(SECTION_COLUMNS))
}

/// A CSV whose sidecar records a shard (a folder may hold other sweeps too).
fn is_shard(csv: &Path) -> bool {
    std::fs::read_to_string(sidecar(csv))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .is_some_and(|v| v["shard"]["index"].is_u64())
}

fn read_part(csv: &Path) -> Result<Part> {
    if !csv.is_file() {
        let what = if csv.exists() {
            "is not a file"
        } else {
            "does not exist"
        };
        return Err(bad(csv.display(), what));
    }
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
/// device where every shard names the same one; the merged sections file, where `sections`
/// joined them (`config.sections_out` the `--sections-out` given, as a sweep's); and under
/// `merged` each shard's file, print, device, wall time and sections file, and the merge's own
/// wall time. Without the merged files' prints (`csv`, `sections_csv`), added where they are
/// known: the copy in a Parquet file's own metadata has none.
fn merged_meta(
    parts: &[Part],
    out: &Path,
    format: TableFormat,
    sections: Option<&Sections>,
    wall_s: f64,
) -> serde_json::Value {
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
        .enumerate()
        .map(|(i, p)| {
            // The sections file where it was found (it may have moved with its shard).
            let sections_file = match sections {
                Some(s) => json!(s.inputs[i].display().to_string()),
                None => p.meta["sections_file"].clone(),
            };
            json!({
                "index": p.index,
                "file": p.csv.display().to_string(),
                "first_row": p.first_row,
                "rows": p.rows,
                "csv": p.meta["csv"],
                "device": p.meta["device"],
                "wall_time_s": p.meta["wall_time_s"],
                "run_id": p.meta["run_id"],
                "sections_file": sections_file,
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
            let given = sections.and_then(|s| s.given.then(|| s.out.display().to_string()));
            c.insert("sections_out".into(), json!(given));
            c.insert("output".into(), json!(out.display().to_string()));
            c.insert("format".into(), json!(format.extension()));
        }
        if let Some(s) = sections {
            o.insert("sections_file".into(), json!(s.out.display().to_string()));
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

/// The shards' sections files and where they are joined.
struct Sections {
    /// The merged sections file, and whether `--sections-out` named it.
    out: PathBuf,
    given: bool,
    format: TableFormat,
    /// Each shard's sections file, in the order of the shards.
    inputs: Vec<PathBuf>,
}

/// Where the shards' sections files are joined, and where each one is: none if the shards
/// recorded no sections, or the rows go to stdout and `--sections-out` is not given. A shard's
/// sections file is taken where its sidecar names it, or, if the shards were moved, beside the
/// shard under the same name; either way it must be the file its sidecar's print describes.
fn plan_sections(a: &MergeArgs, parts: &[Part], format: TableFormat) -> Result<Option<Sections>> {
    let recorded: Vec<Option<&str>> = parts
        .iter()
        .map(|p| p.meta["sections_file"].as_str())
        .collect();
    let with = parts.iter().zip(&recorded).find(|(_, r)| r.is_some());
    let without = parts.iter().zip(&recorded).find(|(_, r)| r.is_none());
    let Some((with, _)) = with else {
        return match &a.sections_out {
            Some(p) => Err(Error::invalid(
                "--sections-out",
                p.display(),
                "needs shards written with --sections (these record no sections file)",
            )),
            None => Ok(None),
        };
    };
    if let Some((without, _)) = without {
        return Err(bad(
            without.csv.display(),
            format!(
                "records no sections file, but {} does: the shards are of two sweeps",
                with.csv.display()
            ),
        ));
    }
    let (out, given) = match (&a.sections_out, &a.output) {
        (Some(p), _) => (p.clone(), true),
        (None, Some(o)) => (crate::app::sweep::default_sections_path(o, format), false),
        // Said in merge's closing line: with the rows on stdout, the sections are not joined.
        (None, None) => return Ok(None),
    };
    let format = match &a.sections_out {
        Some(p) => TableFormat::of_path(p),
        None => format,
    };
    let mut inputs = Vec::new();
    for (p, r) in parts.iter().zip(&recorded) {
        let named = PathBuf::from(r.unwrap_or_default());
        let (found, beside) =
            crate::output::meta::find_described(&named, &p.csv, &p.meta["sections_csv"]);
        let Some(f) = found else {
            let looked = if beside == named {
                named.display().to_string()
            } else {
                format!("{} and {}", named.display(), beside.display())
            };
            return Err(bad(
                p.csv.display(),
                format!(
                    "has no sections file as its sidecar describes it (looked for {looked}: missing, or written by another run); rerun the shard with: {}",
                    rerun(&p.command, p.index, &[p.index], p.count, Some(&p.csv))
                ),
            ));
        };
        inputs.push(f);
    }
    Ok(Some(Sections {
        out,
        given,
        format,
        inputs,
    }))
}

/// Joins the shards' sections files in the order of the shards into `sink`: each one's header
/// must be the sections file's, and its rows lie in its shard's block, in order.
fn join_sections(s: &Sections, parts: &[Part], sink: &mut TableSink) -> Result<()> {
    for (p, f) in parts.iter().zip(&s.inputs) {
        let mut r = TableReader::open(f).map_err(|e| bad(f.display(), e))?;
        if !r.headers().iter().eq(SECTION_COLUMNS) {
            return Err(bad(
                f.display(),
                format!(
                    "is not a sections file (its columns are not {})",
                    SECTION_COLUMNS.join(",")
                ),
            ));
        }
        let block = p.first_row..p.first_row + p.rows;
        let mut last = p.first_row;
        for rec in r.records() {
            let rec = rec.map_err(|e| bad(f.display(), e))?;
            let row: Option<usize> = rec.get(0).and_then(|x| x.parse().ok());
            match row {
                Some(n) if block.contains(&n) && n >= last => last = n,
                _ => {
                    return Err(bad(
                        f.display(),
                        format!(
                            "has row {:?} out of order or outside its shard's rows {}…{}",
                            rec.get(0).unwrap_or(""),
                            block.start,
                            block.end.saturating_sub(1)
                        ),
                    ))
                }
            }
            for (k, cell) in rec.iter().enumerate() {
                sink.cell(cell).map_err(|e| {
                    bad(
                        f.display(),
                        format!("row {last}, column {}: {e}", SECTION_COLUMNS[k]),
                    )
                })?;
            }
            sink.end_row()?;
        }
    }
    Ok(())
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
/// the file name replaced (`part-0.csv` → `part-$i.csv`), else `.$i` before the extension; in
/// double quotes, with the characters the shell reads there (`\` `"` `` ` `` `$`) escaped, all
/// but the `$i`.
fn per_shard_path(path: &str, index: usize) -> String {
    let esc = |s: &str| {
        s.chars().fold(String::new(), |mut o, c| {
            if "\\\"`$".contains(c) {
                o.push('\\');
            }
            o.push(c);
            o
        })
    };
    let (dir, name) = match path.rfind('/') {
        Some(k) => (&path[..=k], &path[k + 1..]),
        None => ("", path),
    };
    let idx = index.to_string();
    let (head, tail) = match name.rfind(&idx) {
        Some(k) => (name[..k].to_string(), &name[k + idx.len()..]),
        None => match name.rfind('.') {
            Some(k) => (format!("{}.", &name[..k]), &name[k..]),
            None => (format!("{name}."), ""),
        },
    };
    format!("\"{}{}$i{}\"", esc(dir), esc(&head), esc(tail))
}

/// The flags of a sweep's command line that name a file it writes.
const PATH_FLAGS: [&str; 5] = ["-o", "--output", "--meta", "--checkpoint", "--sections-out"];

/// The command that reruns the `missing` shards: the recorded command (of shard `index`) with
/// its shard and its output paths made per shard; the rows' path (`-o`) that of `found`, where
/// the merge found shard `index` (the shards may have moved since, or the merge runs elsewhere).
fn rerun(
    command: &[String],
    index: usize,
    missing: &[usize],
    count: usize,
    found: Option<&Path>,
) -> String {
    let mut words: Vec<String> = Vec::new();
    let mut skip = false;
    let mut path_next = false;
    // `--output=FILE` and `-oFILE` as two words, so that their paths are made per shard too.
    let split: Vec<String> = command
        .iter()
        .skip(1)
        .flat_map(|w| {
            let joined = PATH_FLAGS
                .iter()
                .find_map(|f| Some((*f, w.strip_prefix(f)?.strip_prefix('=')?)));
            match joined {
                Some((f, path)) => vec![f.to_string(), path.to_string()],
                None if w.starts_with("-o") && w.len() > 2 => {
                    vec!["-o".to_string(), w[2..].to_string()]
                }
                None => vec![w.clone()],
            }
        })
        .collect();
    for w in &split {
        if skip {
            skip = false;
            continue;
        }
        if path_next {
            path_next = false;
            let rows = matches!(words.last().map(String::as_str), Some("-o" | "--output"));
            let path = match found {
                Some(f) if rows => f.display().to_string(),
                _ => w.clone(),
            };
            words.push(per_shard_path(&path, index));
            continue;
        }
        if PATH_FLAGS.contains(&w.as_str()) {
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
            rerun(&model.command, model.index, &redo, count, Some(&model.csv))
        ),
    ))
}

/// The settings in which the sweeps of two shards' sidecars `a` and `b` differ, each as
/// `name (a's, b's)`: the configurations' keys that the rows hash keeps, an input's values by
/// the input's name, and the backend that ran (for `--backend auto`, the one it picked).
fn differences(a: &serde_json::Value, b: &serde_json::Value) -> Vec<String> {
    use serde_json::Value;
    // Two values briefly: a long list by its length and ends, or, where those agree, by its
    // first element that differs.
    let pair = |x: &Value, y: &Value| -> String {
        let brief = |v: &Value| match v.as_array() {
            Some(xs) if xs.len() > 3 => format!(
                "{} values {}…{}",
                xs.len(),
                xs[0],
                xs.last().unwrap_or(&Value::Null)
            ),
            _ => v.to_string(),
        };
        let (bx, by) = (brief(x), brief(y));
        match (x.as_array(), y.as_array()) {
            (Some(xs), Some(ys)) if bx == by => {
                let k = xs.iter().zip(ys).position(|(p, q)| p != q).unwrap_or(0);
                format!("value {k}: {}, {}", xs[k], ys[k])
            }
            _ => format!("{bx}, {by}"),
        }
    };
    let mut out = Vec::new();
    let (ca, cb) = (&a["config"], &b["config"]);
    if !(ca.is_object() && cb.is_object()) {
        return out;
    }
    let mut keys: Vec<&String> = [ca, cb]
        .iter()
        .filter_map(|c| c.as_object())
        .flat_map(|o| o.keys())
        .collect();
    keys.sort();
    keys.dedup();
    let left_out = crate::app::sweep::NOT_THE_ROWS;
    for k in keys.into_iter().filter(|k| !left_out.contains(&k.as_str())) {
        if k == "values" {
            // [[name, [values…]], …]: by input.
            let by = |c: &Value| -> Vec<(String, Value)> {
                c["values"]
                    .as_array()
                    .into_iter()
                    .flatten()
                    .filter_map(|p| Some((p[0].as_str()?.to_string(), p[1].clone())))
                    .collect()
            };
            let (va, vb) = (by(ca), by(cb));
            for (name, x) in &va {
                let y = vb.iter().find(|(n, _)| n == name).map(|(_, y)| y);
                match y {
                    Some(y) if y == x => {}
                    Some(y) => out.push(format!("{name} ({})", pair(x, y))),
                    None => out.push(format!("{name} ({x}, none)")),
                }
            }
        } else if ca[k] != cb[k] {
            out.push(format!("{k} ({})", pair(&ca[k], &cb[k])));
        }
    }
    let (da, db) = (&a["device"]["backend"], &b["device"]["backend"]);
    if da != db {
        out.push(format!("the backend that ran ({da}, {db})"));
    }
    out
}

/// The build of a shard whose sidecar records none (written before build ids).
const UNRECORDED: &str = "unrecorded";

/// The shards form one whole split: one count, rows hash and row total, each index once, one
/// build, none missing (else the command that reruns the missing ones).
fn check_set(a: &MergeArgs, parts: &[Part]) -> Result<()> {
    let first = &parts[0];
    let (count, hash, total) = (first.count, &first.rows_hash, first.total_rows);
    for p in parts {
        if p.count != count && p.rows_hash == *hash {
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
        if p.count != count || p.rows_hash != *hash || p.total_rows != total {
            let diffs = differences(&first.meta, &p.meta);
            if diffs.is_empty() && p.build != first.build {
                // Two builds' hashes of one sweep may differ (the hash's inputs changed): the
                // builds are what to name, with the command that reruns the odd ones.
                one_build(parts, count, &[])?;
            }
            let how = if diffs.is_empty() {
                format!("rows hash {hash}, this one {}", p.rows_hash)
            } else {
                format!("they differ in {}", diffs.join("; "))
            };
            let split = if p.count == count {
                String::new()
            } else {
                format!(
                    ", and it was split into {count} shards, this one into {}",
                    p.count
                )
            };
            return Err(bad(
                p.csv.display(),
                format!(
                    "is a shard of another sweep than {} ({how}{split}): merge the shards of one sweep",
                    first.csv.display(),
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
    one_build(parts, count, &missing)?;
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
                rerun(
                    &first.command,
                    first.index,
                    &missing,
                    count,
                    Some(&first.csv)
                )
            ),
        ));
    }
    Ok(())
}

/// The merged file, its sidecar and the merged sections file must be none of the inputs (the
/// shards, their sidecars, their sections files) and each other.
fn check_paths(a: &MergeArgs, files: &[PathBuf], sections: Option<&Sections>) -> Result<()> {
    let mut ins: Vec<PathBuf> = files.iter().map(|f| sidecar(f)).collect();
    ins.extend(files.iter().cloned());
    if let Some(s) = sections {
        ins.extend(s.inputs.iter().cloned());
    }
    let ins: Vec<(&str, &Path)> = ins.iter().map(|f| ("merge", f.as_path())).collect();
    let mut outs: Vec<(&str, PathBuf)> = Vec::new();
    if let Some(o) = a.output.as_deref() {
        outs.push(("--output", o.to_path_buf()));
        outs.push(("--output's sidecar", sidecar(o)));
    }
    if let Some(s) = sections {
        outs.push(("--sections-out", s.out.clone()));
    }
    let outs: Vec<(&str, &Path)> = outs.iter().map(|(f, p)| (*f, p.as_path())).collect();
    crate::output::paths::check_outputs(&outs, &ins)
}

/// The shards' rows, in order and without their `row` column, into a sink of `format` at the
/// output (stdout without one): each shard's rows numbered on from the last one's, its header
/// the first shard's, its row count its sidecar's.
fn write_rows(a: &MergeArgs, parts: &[Part], format: TableFormat) -> Result<TableSink> {
    let mut sink: Option<TableSink> = None;
    let mut first_header: Option<csv::StringRecord> = None;
    let mut next_row = 0usize;
    for p in parts {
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
    let total = parts[0].total_rows;
    if next_row != total {
        return Err(bad(
            "the shards",
            format!("hold {next_row} rows of the sweep's {total}"),
        ));
    }
    Ok(sink.expect("at least one shard"))
}

/// `duffsweep merge`.
pub fn run(a: &MergeArgs) -> Result<()> {
    let t0 = std::time::Instant::now();
    let format = crate::config::table_format(a.format, a.output.as_deref())?;
    let files = shard_files(&a.inputs)?;
    let mut parts: Vec<Part> = files.iter().map(|f| read_part(f)).collect::<Result<_>>()?;
    parts.sort_by_key(|p| p.index);
    check_set(a, &parts)?;
    let sections = plan_sections(a, &parts, format)?;
    check_paths(a, &files, sections.as_ref())?;
    // The sections first: with the rows on stdout, a bad sections file must stop the merge
    // before any row is out.
    let sec_sink = match &sections {
        Some(s) => {
            let mut k = TableSink::new(s.format, &columns(&SECTION_COLUMNS), Some(&s.out))?;
            join_sections(s, &parts, &mut k)?;
            Some(k)
        }
        None => None,
    };
    let sink = write_rows(a, &parts, format)?;
    let print = |(bytes, h): (u64, u64)| serde_json::json!({ "bytes": bytes, "xxh64": format!("{h:016x}") });
    let done = || {
        if !a.quiet {
            let to = a
                .output
                .as_deref()
                .map_or("stdout".into(), |o| o.display().to_string());
            let recorded = parts.iter().any(|p| p.meta["sections_file"].is_string());
            let sec = match &sections {
                Some(s) => format!(", their sections to {}", s.out.display()),
                None if recorded => {
                    "; their sections files not joined (give --sections-out FILE to join them)"
                        .into()
                }
                None => String::new(),
            };
            let (n, rows) = (parts.len(), parts.iter().map(|p| p.rows).sum::<usize>());
            let s = |k: usize| if k == 1 { "" } else { "s" };
            crate::note!(
                "duffsweep merge: {n} shard{}, {rows} row{} to {to}{sec}",
                s(n),
                s(rows)
            );
        }
    };
    let Some(out) = a.output.as_deref() else {
        sink.finish(&[])?;
        if let Some(k) = sec_sink {
            k.finish(&[])?;
        }
        done();
        return Ok(());
    };
    // As a sweep's: the sidecar's copy in a Parquet file's own metadata, then the sidecar.
    let wall = t0.elapsed().as_secs_f64();
    let mut meta = merged_meta(&parts, out, format, sections.as_ref(), wall);
    let embedded = serde_json::to_string(&meta).unwrap_or_default();
    let key = crate::app::sweep::PARQUET_META_KEY;
    let sec_print = match sec_sink {
        Some(k) => Some(print(k.finish(&[(key, embedded.clone())])?)),
        None => None,
    };
    let rows_print = print(sink.finish(&[(key, embedded)])?);
    if let Some(o) = meta.as_object_mut() {
        if let Some(p) = sec_print {
            o.insert("sections_csv".into(), p);
        }
        o.insert("csv".into(), rows_print);
    }
    crate::output::meta::write_json(&sidecar(out), &meta)?;
    done();
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::rerun;
    use std::path::Path;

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
            rerun(&cmd, 1, &[0, 2], 4, None),
            "for i in 0 2; do duffsweep sweep --phi0 '0.5 0.6' -o \"out/part-$i.csv\" --sections 8 \
             --sections-out \"sec-$i.csv\" --shard $i/4; done"
        );
        let ck: Vec<String> = ["duffsweep", "sweep", "--checkpoint", "c.ck", "--shard=2/3"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert_eq!(
            rerun(&ck, 2, &[1], 3, None),
            "for i in 1; do duffsweep sweep --checkpoint \"c.$i.ck\" --shard $i/3; done"
        );
        // Joined forms are split; the rows go where the merge found the shard (its folder's
        // characters that the shell reads in double quotes escaped).
        let joined: Vec<String> = [
            "duffsweep",
            "sweep",
            "--output=part-0.csv",
            "--meta=m-0.json",
            "--shard=0/3",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        assert_eq!(
            rerun(&joined, 0, &[1, 2], 3, Some(Path::new("a$b/part-0.csv"))),
            "for i in 1 2; do duffsweep sweep --output \"a\\$b/part-$i.csv\" --meta \"m-$i.json\" \
             --shard $i/3; done"
        );
        let short: Vec<String> = ["duffsweep", "sweep", "-opart-0.csv", "--shard", "0/2"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert_eq!(
            rerun(&short, 0, &[1], 2, Some(Path::new("moved/part-0.csv"))),
            "for i in 1; do duffsweep sweep -o \"moved/part-$i.csv\" --shard $i/2; done"
        );
    }
}
