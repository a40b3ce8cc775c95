//! `duffsweep diagram --from FILE`: the bifurcation diagram of rows already written (a sweep's,
//! or the merge of a sweep's shards, e.g. a Slurm array's), read instead of run. The rows file
//! (CSV or Parquet) gives each row's parameter (and, for `--var amplitude|frequency`, its
//! observable; with `--lyapunov` its exponent), the sections file its sidecar names gives the
//! section points, and the sidecar the model, the section's phase and the figure's parameter
//! line. Both files are streamed in step, a chunk of rows at a time (memory: the histogram and
//! one chunk), and drawn as `diagram` draws a run (`diagram::draw`). No WGSL twin.

use super::diagram::{
    cropped, draw, draw_flags, Accumulator, DrawFlags, Drawing, Named, Var, ALL_COLOUR,
    DOWN_COLOUR, UP_COLOUR,
};
use crate::app::cli::DiagramArgs;
use crate::config::SweepInputs;
use crate::error::{Error, Result};
use crate::models::{Input, Model};
use crate::output::density::Histogram;
use crate::output::meta::{check_sidecar, find_described, sidecar_path};
use crate::output::paths::check_outputs;
use crate::output::tabular::TableReader;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Rows read per chunk: as many as the CPU backend's chunks of the file's sweep hold (65,536,
/// fewer with many sections: `engine::backend::Engine::chunk_cap`), so the first chunk's
/// points, which set an automatic y range, are those of a CPU run's first chunk, and memory is
/// what a run's chunk takes.
fn chunk_rows(config: &Value) -> usize {
    use crate::engine::backend::{section_chunk_cap, SECTION_CHUNK_BYTES_CPU};
    let k = config["sections"]["k"].as_u64().unwrap_or(0) as u32;
    let word = if config["precision"].as_str() == Some("f64") {
        8
    } else {
        4
    };
    (1usize << 16).min(section_chunk_cap(SECTION_CHUNK_BYTES_CPU, k, word))
}

fn bad(from: &Path, why: impl ToString) -> Error {
    Error::invalid("--from", from.display(), why)
}

/// The first sweep flag given (other than -o, --quiet and --lyapunov, which checks the file):
/// with `--from` the file's sidecar says what the sweep was.
fn sweep_flag(inp: &SweepInputs) -> Option<&'static str> {
    if inp.model.is_some() {
        return Some("--model");
    }
    if let Some((i, _)) = inp.ranges.iter().find(|(_, g)| g.is_some()) {
        return Some(i.flag());
    }
    inp.given_flags()
        .into_iter()
        .find(|&(f, given)| given && f != "--lyapunov")
        .map(|(f, _)| f)
}

/// The sections file of `from`'s sweep: where its sidecar names it, or beside `from` under the
/// same name (the files moved together), and the one its print describes.
fn sections_file(from: &Path, side: &Value) -> Result<PathBuf> {
    let Some(named) = side["sections_file"].as_str().map(PathBuf::from) else {
        return Err(bad(
            from,
            "has a sidecar that names no sections file (written before merge joined sections: merge the shards again)",
        ));
    };
    let (found, beside) = find_described(&named, from, &side["sections_csv"]);
    found.ok_or_else(|| {
        let looked = if beside == named {
            named.display().to_string()
        } else {
            format!("{} and {}", named.display(), beside.display())
        };
        let why = if named.is_file() || beside.is_file() {
            "is not the one its sidecar's print describes (written by another run)"
        } else {
            "is missing (keep it beside the rows file under its name)"
        };
        bad(
            from,
            format!("has a sections file that {why}; looked for {looked}"),
        )
    })
}

/// The column `name` of the rows' header.
fn column(from: &Path, h: &csv::StringRecord, name: &str) -> Result<usize> {
    h.iter().position(|c| c == name).ok_or_else(|| {
        bad(
            from,
            format!("has no '{name}' column; expected the rows of duffsweep sweep or merge"),
        )
    })
}

/// A problem with the sections file `sec` that the sidecar of `from` names.
fn bad_sections(from: &Path, sec: &Path, why: impl std::fmt::Display) -> Error {
    bad(
        from,
        format!("names the sections file {}, which {why}", sec.display()),
    )
}

/// A validated `diagram --from FILE`: what to draw, and the file's sidecar.
struct Request {
    draw: DrawFlags,
    model: Model,
    side: Value,
    side_path: PathBuf,
    /// The sections file, for a section variable.
    sections: Option<PathBuf>,
}

/// Checks the flags against the file and its sidecar, every problem bad input naming its flag
/// or the file.
fn request(a: &DiagramArgs, from: &Path) -> Result<Request> {
    let draw = draw_flags(a)?;
    let (var, param) = (draw.var, draw.param);
    let given = if a.sweep.shard_from_env {
        Some("--shard-from-env")
    } else {
        sweep_flag(&a.sweep.inputs())
    };
    if let Some(flag) = given {
        return Err(Error::flag_only(
            flag,
            "is a sweep's flag: with --from FILE the sweep is the file's (its sidecar says how it ran); leave it out",
        ));
    }
    if a.overlay.is_some() {
        return Err(Error::flag_only(
            "--overlay",
            "needs the sweep's flags, not a file: leave it out with --from (or draw the sweep itself)",
        ));
    }
    let side_path = sidecar_path(from);
    let side: Value = std::fs::read_to_string(&side_path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .ok_or_else(|| {
            bad(
                from,
                format!(
                    "has no readable sidecar {} (give the rows of duffsweep sweep -o FILE or merge -o FILE, which write FILE.json beside them; not a sections file)",
                    side_path.display()
                ),
            )
        })?;
    check_sidecar("--from", from)?;
    if side["shard"].is_object() {
        return Err(bad(
            from,
            "is one shard of a sweep; merge the shards first (duffsweep merge DIR -o FILE) and draw FILE",
        ));
    }
    let config = &side["config"];
    let model = [Model::Forced, Model::SelfSustained, Model::Coupled]
        .into_iter()
        .find(|m| config["model"].as_str() == Some(m.name()))
        .ok_or_else(|| bad(from, "has a sidecar that names no model"))?;
    if !model.uses(param) {
        return Err(Error::invalid(
            "--param",
            &a.param,
            format!("the {} model does not use {}", model.name(), param.column()),
        ));
    }
    if matches!(var, Var::X2 | Var::V2) && model != Model::Coupled {
        return Err(Error::invalid(
            "--var",
            var.name(),
            "x2 and v2 exist in the coupled model only",
        ));
    }
    if let (Some(s), true) = (&a.lyapunov_range, config["lyapunov"].is_null()) {
        return Err(bad(
            from,
            format!("has no Lyapunov exponents (its sweep ran without --lyapunov) to draw in --lyapunov-range {s}: rerun the sweep (or its shards) with --lyapunov, or leave --lyapunov-range out"),
        ));
    }
    if a.sweep.lyapunov && config["lyapunov"].is_null() {
        return Err(bad(
            from,
            "has no Lyapunov exponents (its sweep ran without --lyapunov): rerun the sweep (or its shards) with --lyapunov, or leave --lyapunov out (the panel is drawn whenever the rows have them)",
        ));
    }
    let sections = if var.sections() {
        if config["sections"].is_null() {
            return Err(bad(
                from,
                format!(
                    "holds no section points for --var {} (its sweep ran without --sections): draw --var amplitude or frequency, or rerun the sweep (or its shards) with --sections K (diagram running a sweep itself records 64)",
                    var.name()
                ),
            ));
        }
        Some(sections_file(from, &side)?)
    } else {
        None
    };
    Ok(Request {
        draw,
        model,
        side,
        side_path,
        sections,
    })
}

/// First pass over the rows: the parameter's range (the x box) and the number of rows.
fn x_range(a: &DiagramArgs, from: &Path, pcol: usize, param: Input) -> Result<((f64, f64), usize)> {
    let mut rows = TableReader::open(from).map_err(|e| bad(from, e))?;
    let (mut lo, mut hi, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0usize);
    for rec in rows.numbers([pcol]) {
        let [x] = rec.map_err(|e| bad(from, e))?;
        if x.is_finite() {
            (lo, hi) = (lo.min(x), hi.max(x));
        }
        n += 1;
    }
    if n == 0 {
        return Err(bad(from, "has no rows"));
    }
    if !(hi > lo) {
        return Err(Error::invalid(
            "--param",
            &a.param,
            format!(
                "{} takes a single value in {}; draw a swept parameter",
                param.column(),
                from.display()
            ),
        ));
    }
    Ok(((lo, hi), n))
}

/// Second pass: the `n` rows a chunk at a time into `acc`, the section points of the same rows
/// read beside them. `cols`: the rows' parameter, y (for an observable) and λ (with
/// `--lyapunov`) columns, None where not drawn.
fn accumulate(
    from: &Path,
    r: &Request,
    (pcol, ycol, lcol): (usize, Option<usize>, Option<usize>),
    n: usize,
    acc: &mut Accumulator,
) -> Result<()> {
    // A column not drawn is read as the parameter's again.
    let (yc, lc) = (ycol.unwrap_or(pcol), lcol.unwrap_or(pcol));
    let mut rows = TableReader::open(from).map_err(|e| bad(from, e))?;
    let mut records = rows.numbers([pcol, yc, lc]);
    let mut sec_reader = match &r.sections {
        Some(p) => {
            let sr = TableReader::open(p).map_err(|e| bad_sections(from, p, e))?;
            let col = |name: &str| {
                sr.headers()
                    .iter()
                    .position(|c| c == name)
                    .ok_or_else(|| bad_sections(from, p, format!("has no '{name}' column")))
            };
            let cols = [col("row")?, col(r.draw.var.name())?];
            Some((sr, cols, p))
        }
        None => None,
    };
    let mut sec = sec_reader
        .as_mut()
        .map(|(sr, cols, p)| (sr.numbers(*cols).peekable(), &**p));
    let chunk = chunk_rows(&r.side["config"]);
    let (mut first, mut last) = (0usize, 0usize);
    loop {
        let mut px = Vec::with_capacity(chunk);
        let mut pts = Vec::new();
        let mut lp = Vec::new();
        for rec in records.by_ref().take(chunk) {
            let [x, y, l] = rec.map_err(|e| bad(from, e))?;
            px.push(x);
            if ycol.is_some() {
                pts.push((x, y));
            }
            if lcol.is_some() {
                lp.push((x, l));
            }
        }
        if px.is_empty() {
            break;
        }
        if let Some((it, p)) = sec.as_mut() {
            let end = (first + px.len()) as f64;
            while let Some(rec) = it.next_if(|r| r.as_ref().map_or(true, |[row, _]| *row < end)) {
                let [row, y] = rec.map_err(|e| bad_sections(from, p, e))?;
                // A row number: whole, and not before the last crossing's.
                let r = row as usize;
                if !(row >= 0.0 && row.fract() == 0.0 && r >= first.max(last)) {
                    return Err(bad_sections(
                        from,
                        p,
                        format!("has a crossing of row {row} out of order (after row {last})"),
                    ));
                }
                last = r;
                pts.push((px[r - first], y));
            }
        }
        acc.add(pts, lcol.map(|_| lp));
        first += px.len();
    }
    if first != n {
        return Err(bad(
            from,
            format!("changed while being read ({n} rows, then {first})"),
        ));
    }
    if let Some((it, p)) = sec.as_mut() {
        if let Some(rec) = it.next() {
            let row = rec.map_or(f64::NAN, |[row, _]| row);
            return Err(bad_sections(
                from,
                p,
                format!(
                    "has a crossing of row {row}, not one of the file's {n} rows (the two are of different runs)"
                ),
            ));
        }
    }
    Ok(())
}

/// `duffsweep diagram --from FILE`.
pub(super) fn run(a: &DiagramArgs, from: &Path, t0: Instant) -> Result<()> {
    let r = request(a, from)?;
    let meta_path = sidecar_path(&r.draw.png);
    let mut outs: Vec<(&str, &Path)> = vec![("--output", &r.draw.png), ("sidecar", &meta_path)];
    if let Some(c) = &a.counts {
        outs.push(("--counts", c));
    }
    let mut ins: Vec<(&str, &Path)> = vec![("--from", from), ("--from", &r.side_path)];
    if let Some(s) = &r.sections {
        ins.push(("--from", s));
    }
    check_outputs(&outs, &ins)?;
    let config = &r.side["config"];
    let h = TableReader::open(from)
        .map_err(|e| bad(from, e))?
        .headers()
        .clone();
    let pcol = column(from, &h, r.draw.param.column())?;
    let (x, n) = x_range(a, from, pcol, r.draw.param)?;
    let lyap = !config["lyapunov"].is_null();
    let ycol = match r.draw.var {
        Var::Amplitude => Some(column(from, &h, "amplitude")?),
        Var::Frequency => Some(column(from, &h, "frequency")?),
        _ => None,
    };
    let lcol = if lyap {
        Some(column(from, &h, "lyapunov")?)
    } else {
        None
    };
    let mut acc = Accumulator {
        var: r.draw.var,
        param: r.draw.param as usize,
        bins: r.draw.bins,
        x,
        y: r.draw.y_given,
        y_fixed: r.draw.y_given.is_some(),
        lyap_fixed: r.draw.lyap_given.is_some(),
        hist: None,
        lyap,
        lyap_y: r.draw.lyap_given,
        lyap_hist: None,
    };
    accumulate(from, &r, (pcol, ycol, lcol), n, &mut acc)?;
    let hist = acc
        .hist
        .unwrap_or_else(|| Histogram::new(r.draw.bins.0, r.draw.bins.1, x, (-1.0, 1.0)));
    // A ramp's file holds one direction of it: its layer is named and coloured as `diagram
    // --ramp` draws that direction.
    let (name, lname, colour) = match config["ramp"]["down"].as_bool() {
        None => ("all", "lyapunov", ALL_COLOUR),
        Some(false) => ("up", "lyapunov-up", UP_COLOUR),
        Some(true) => ("down", "lyapunov-down", DOWN_COLOUR),
    };
    let main: Vec<Named> = vec![(name.into(), cropped(hist, r.draw.y_given.is_some()), colour)];
    let lower: Vec<Named> = acc
        .lyap_hist
        .map(|h| {
            vec![(
                lname.into(),
                cropped(h, r.draw.lyap_given.is_some()),
                colour,
            )]
        })
        .unwrap_or_default();
    let d = Drawing {
        png: &r.draw.png,
        counts: a.counts.as_deref(),
        quiet: a.sweep.quiet,
        model: r.model,
        param: r.draw.param,
        var: r.draw.var,
        bins: r.draw.bins,
        psi: config["sections"]["phase"].as_f64().unwrap_or(0.0),
        params: params_line(config, r.model, r.draw.param),
        curves: Vec::new(),
        overlay: None,
    };
    let source = json!({
        "file": from.display().to_string(),
        "csv": r.side["csv"],
        "sections_file": r.sections.as_ref().map(|p| p.display().to_string()),
        "sections_csv": r.sections.as_ref().map(|_| r.side["sections_csv"].clone()),
    });
    draw(
        d,
        (&main, &lower),
        (config, &r.side["device"]),
        Some(source),
        t0,
    )?;
    if !a.sweep.quiet {
        let sections = match &r.sections {
            Some(p) => format!(" and their section points from {}", p.display()),
            None => String::new(),
        };
        crate::note!(
            "duffsweep diagram: {n} rows from {}{sections} drawn to {}",
            from.display(),
            r.draw.png.display()
        );
    }
    Ok(())
}

/// The figure's second line from a sidecar's configuration, as `diagram` writes a run's.
fn params_line(config: &Value, model: Model, param: Input) -> String {
    let values: Vec<Vec<f64>> = Input::ALL
        .iter()
        .map(|i| {
            config["values"]
                .as_array()
                .and_then(|v| v.iter().find(|e| e[0].as_str() == Some(i.column())))
                .and_then(|e| e[1].as_array())
                .map(|v| v.iter().filter_map(Value::as_f64).collect())
                .unwrap_or_default()
        })
        .collect();
    let sections = config["sections"]["k"]
        .as_u64()
        .map(|k| (k, config["sections"]["t_transient"].as_f64().unwrap_or(0.0)));
    let num = |k: &str| config[k].as_f64().unwrap_or(f64::NAN);
    super::diagram::params_text(model, param, &values, sections, (num("dt"), num("t_end")))
}
