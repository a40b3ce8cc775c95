//! Parquet output through the binary (`-o FILE.parquet`, `--format`): the same rows as the CSV
//! of the same sweep, cell for cell (the CSV cell is the Parquet value printed as the CSV
//! prints its column), typed columns, the sidecar in the file's metadata, sections likewise,
//! several row groups; `analyze attractors`, `--points` and `merge` read it; pyarrow reads it
//! when Python has it (CI installs it); bad `--format` is refused with no output.

mod common;
use common::{assert_bad, run_ok};
use duffsweep::output::tabular::TableReader;
use std::path::Path;

const SWEEP: &[&str] = &[
    "sweep",
    "--quiet",
    "--backend",
    "cpu",
    "--model",
    "forced",
    "--omega",
    "1.2:2.1:10",
    "--x0",
    "-3,0,5",
    "--v0",
    "0,2",
    "--t-end",
    "300",
];

fn with<'a>(extra: &[&'a str]) -> Vec<&'a str> {
    SWEEP.iter().copied().chain(extra.iter().copied()).collect()
}

/// Header and rows of a file as the reader gives them.
fn rows(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = TableReader::open(path).unwrap();
    let h = r.headers().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|x| x.unwrap().iter().map(String::from).collect())
        .collect();
    (h, rows)
}

/// The CSV and the Parquet of one sweep hold the same cells: a number reads back as the same
/// f64 (the CSV's 10-digit columns as the Parquet value rounded to 10 digits), empty is null.
fn assert_same_cells(csv: &Path, pq: &Path) {
    let (hc, rc) = rows(csv);
    let (hp, rp) = rows(pq);
    assert_eq!(hc, hp);
    assert_eq!(rc.len(), rp.len());
    for (n, (a, b)) in rc.iter().zip(&rp).enumerate() {
        for (k, (x, y)) in a.iter().zip(b).enumerate() {
            let col = &hc[k];
            let kind = duffsweep::app::rows::kind_of(col);
            use duffsweep::output::tabular::ColKind;
            match (x.parse::<f64>(), y.parse::<f64>()) {
                (Ok(u), Ok(v)) if kind == ColKind::Float => {
                    let rounded: f64 = format!("{v:.9e}").parse().unwrap();
                    assert_eq!(u, rounded, "row {n}, {col}: CSV {x}, Parquet {y}");
                }
                (Ok(u), Ok(v)) => assert_eq!(u, v, "row {n}, {col}"),
                _ => assert_eq!(x, y, "row {n}, {col}"),
            }
        }
    }
}

#[test]
fn parquet_rows_equal_the_csv_rows_and_carry_the_sidecar() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    run_ok(d, &with(&["--sections", "8", "-o", "a.csv"]));
    run_ok(d, &with(&["--sections", "8", "-o", "a.parquet"]));
    // --format wins over a name with no extension it knows.
    run_ok(
        d,
        &with(&["--sections", "8", "--format", "parquet", "-o", "b.out"]),
    );
    assert!(d.join("a.sections.parquet").exists());
    assert!(d.join("a.parquet.json").exists());
    assert_same_cells(&d.join("a.csv"), &d.join("a.parquet"));
    assert_same_cells(&d.join("a.sections.csv"), &d.join("a.sections.parquet"));
    assert_same_cells(&d.join("a.csv"), &d.join("b.out"));
    let (_, r) = rows(&d.join("a.parquet"));
    assert_eq!(r.len(), 60);
    // The sidecar's content is in the file's metadata, its config naming the format.
    let meta = TableReader::parquet_meta(&d.join("a.parquet"), "duffsweep.meta").unwrap();
    let v: serde_json::Value = serde_json::from_str(&meta).unwrap();
    assert_eq!(v["config"]["format"], "parquet");
    assert_eq!(v["n_trajectories"], 60);
    assert!(v["sections_csv"]["bytes"].as_u64().unwrap() > 0);
    let side: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("a.parquet.json")).unwrap()).unwrap();
    assert_eq!(side["run_id"], v["run_id"]);
    assert_eq!(
        side["csv"]["bytes"].as_u64().unwrap(),
        std::fs::metadata(d.join("a.parquet")).unwrap().len()
    );
    // analyze reads both formats alike.
    let ac = run_ok(d, &["analyze", "attractors", "a.csv", "--quiet"]);
    let ap = run_ok(d, &["analyze", "attractors", "a.parquet", "--quiet"]);
    assert_eq!(ac, ap);
    assert!(ac.lines().count() > 10, "{ac}");
}

#[test]
fn points_and_merge_read_parquet() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // --points from a Parquet file: the same rows as from the CSV.
    run_ok(d, &with(&["-o", "pts.csv"]));
    run_ok(d, &with(&["-o", "pts.parquet"]));
    let again = |points: &str, out: &str| {
        let base = "sweep --quiet --backend cpu --model forced --t-end 100 --points";
        let mut args: Vec<&str> = base.split_whitespace().collect();
        args.extend([points, "-o", out]);
        run_ok(d, &args);
    };
    again("pts.csv", "from-csv.csv");
    again("pts.parquet", "from-pq.csv");
    assert_eq!(
        std::fs::read(d.join("from-csv.csv")).unwrap(),
        std::fs::read(d.join("from-pq.csv")).unwrap()
    );
    // Parquet shards merge into the monolithic CSV byte for byte, and into a Parquet file with
    // the monolithic Parquet's cells.
    run_ok(d, &with(&["-o", "whole.csv"]));
    run_ok(d, &with(&["-o", "whole.parquet"]));
    for i in 0..3 {
        let s = format!("{i}/3");
        let o = format!("part-{i}.parquet");
        run_ok(d, &with(&["--shard", &s, "-o", &o]));
    }
    run_ok(d, &["merge", ".", "-o", "merged.csv"]);
    assert_eq!(
        std::fs::read(d.join("merged.csv")).unwrap(),
        std::fs::read(d.join("whole.csv")).unwrap()
    );
    run_ok(d, &["merge", ".", "-o", "merged.parquet"]);
    assert_eq!(
        rows(&d.join("merged.parquet")),
        rows(&d.join("whole.parquet"))
    );
    // The merged Parquet file is typed like the sweep's.
    assert!(duffsweep::output::tabular::is_parquet(
        &d.join("merged.parquet")
    ));
}

#[test]
fn several_row_groups_stream_and_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let args: Vec<&str> = "sweep --quiet --backend cpu --model forced --omega 1.5 --x0 -4,4 \
        --v0 -4,4 --sample uniform:70000 --t-end 20 --t-measure 17"
        .split_whitespace()
        .collect();
    let mut a = args.clone();
    a.extend(["-o", "big.parquet"]);
    run_ok(d, &a);
    let mut b = args.clone();
    b.extend(["-o", "big.csv"]);
    run_ok(d, &b);
    assert_same_cells(&d.join("big.csv"), &d.join("big.parquet"));
    let f = std::fs::File::open(d.join("big.parquet")).unwrap();
    use parquet::file::reader::FileReader;
    let r = parquet::file::serialized_reader::SerializedFileReader::new(f).unwrap();
    let m = r.metadata();
    assert_eq!(m.num_row_groups(), 2, "65536 rows a group");
    assert_eq!(m.file_metadata().num_rows(), 70000);
    let col = m.row_group(0).column(14);
    assert!(
        matches!(col.compression(), parquet::basic::Compression::ZSTD(_)),
        "{:?}",
        col.compression()
    );
    // Number columns have no dictionary and are byte-stream-split: a measured column and a
    // sampled input.
    use parquet::basic::Encoding;
    for name in ["frequency", "x0"] {
        let c = m.row_group(0).columns().iter();
        let c = c
            .clone()
            .find(|c| c.column_path().string() == name)
            .unwrap();
        let enc: Vec<Encoding> = c.encodings().collect();
        assert!(
            enc.contains(&Encoding::BYTE_STREAM_SPLIT),
            "{name}: {enc:?}"
        );
    }
}

/// Independent of our reader: pyarrow reads the file, its types and values, where Python has it.
#[test]
fn pyarrow_reads_the_file_with_the_csv_values() {
    let ok = std::process::Command::new("python3")
        .args(["-c", "import pyarrow.parquet"])
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        eprintln!("skipped: python3 with pyarrow is not installed (.ci/run installs it)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    run_ok(d, &with(&["--lyapunov", "--sections", "4", "-o", "a.csv"]));
    run_ok(
        d,
        &with(&["--lyapunov", "--sections", "4", "-o", "a.parquet"]),
    );
    let script = r#"
import csv, json, sys
import pyarrow.parquet as pq
t = pq.read_table(sys.argv[1])
types = {f.name: str(f.type) for f in t.schema}
if "status" in types:
    assert types["omega_drive"] == "double" and types["period"] == "int64", types
    assert types["status"] == "string" and types["frequency"] == "double", types
else:
    assert types["row"] == "int64" and types["k"] == "int64" and types["t"] == "double", types
meta = json.loads(t.schema.metadata[b"duffsweep.meta"])
assert meta["config"]["format"] == "parquet"
cols = t.to_pydict()
rows = list(csv.reader(open(sys.argv[2])))
head = rows[0]
assert head == t.column_names, (head, t.column_names)
ten = {"frequency", "amplitude", "peak", "phase_lag", "amplitude2", "freq_spread",
       "amp_spread", "settle_estimate", "lyapunov", "t", "x", "v", "x2", "v2"}
n = 0
for i, r in enumerate(rows[1:]):
    for name, c in zip(head, r):
        v = cols[name][i]
        if c == "":
            assert v is None, (i, name, v)
        elif isinstance(v, str):
            assert v == c, (i, name, v, c)
        elif name in ten:
            assert float(c) == float("%.9e" % v), (i, name, c, v)
        else:
            assert float(c) == v, (i, name, c, v)
        n += 1
print(n)
"#;
    for (pq, csv) in [
        ("a.parquet", "a.csv"),
        ("a.sections.parquet", "a.sections.csv"),
    ] {
        let o = std::process::Command::new("python3")
            .args(["-c", script, pq, csv])
            .current_dir(d)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{pq}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let n: usize = String::from_utf8_lossy(&o.stdout).trim().parse().unwrap();
        assert!(n > 1000, "{pq}: {n} cells compared");
    }
}

#[test]
fn bad_format_is_refused_with_no_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    assert_bad(d, &with(&["--format", "parquet"]), "--format", &[]);
    assert_bad(
        d,
        &with(&["--format", "parquet", "-o", "x.csv"]),
        "contradicts -o x.csv",
        &["x.csv", "x.csv.json", "x.parquet"],
    );
    assert_bad(
        d,
        &with(&["--format", "csv", "-o", "x.parquet"]),
        "contradicts",
        &["x.parquet", "x.parquet.json"],
    );
}
