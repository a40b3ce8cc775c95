//! `duffsweep diagram --from FILE`: the bifurcation diagram of rows already written (a sweep's,
//! or the merge of a sweep's shards, e.g. a Slurm array's), read instead of run. The rows file
//! (CSV or Parquet) gives each row's parameter (and, for `--var amplitude|frequency`, its
//! observable; with `--lyapunov` its exponent), the sections file its sidecar names gives the
//! section points, and the sidecar the model, the section's phase and the figure's parameter
//! line. Both files are streamed in step, a chunk of rows at a time (memory: the histogram and
//! one chunk), and drawn as `diagram` draws a run (`diagram::draw`). No WGSL twin.

use super::diagram::{
    bins, draw, param_input, png_output, y_range, Accumulator, Drawing, Named, Var, CROP_PAD,
};
use crate::app::cli::DiagramArgs;
use crate::config::SweepInputs;
use crate::error::{Error, Result};
use crate::models::{Input, Model};
use crate::output::meta::{check_sidecar, find_described, sidecar_path};
use crate::output::paths::check_outputs;
use crate::output::tabular::TableReader;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Rows read per chunk: the first chunk's points set an automatic y range, as a run's first
/// chunk does (a run's chunk length depends on its backend, so an automatic range may differ
/// slightly from the run's; `--y-range` gives the same bins).
const CHUNK: usize = 65_536;

fn bad(from: &Path, why: impl ToString) -> Error {
    Error::invalid("--from", from.display(), why)
}

/// The first sweep flag given (other than -o and --quiet): with `--from` the file's sidecar
/// says what the sweep was.
fn sweep_flag(inp: &SweepInputs) -> Option<&'static str> {
    if inp.model.is_some() {
        return Some("--model");
    }
    if let Some((i, _)) = inp.ranges.iter().find(|(_, g)| g.is_some()) {
        return Some(i.flag());
    }
    [
        ("--beta-tilde", inp.beta_tilde.is_some()),
        ("--dt", inp.dt.is_some()),
        ("--t-end", inp.t_end.is_some()),
        ("--t-measure", inp.t_measure.is_some()),
        ("--settle-tol", inp.settle_tol.is_some()),
        ("--method", inp.method.is_some()),
        ("--precision", inp.precision.is_some()),
        ("--backend", inp.backend.is_some()),
        ("--meta", inp.meta.is_some()),
        ("--ramp", inp.ramp.is_some()),
        ("--ramp-down", inp.ramp_down),
        ("--config", inp.config_file.is_some()),
        ("--points", inp.points.is_some()),
        ("--shard", inp.shard.is_some()),
        ("--sections", inp.sections.is_some()),
        ("--sections-out", inp.sections_out.is_some()),
        ("--section-phase", inp.section_phase.is_some()),
        ("--t-transient", inp.t_transient.is_some()),
        ("--lyapunov", inp.lyapunov),
        ("--sample", inp.sample.is_some()),
        ("--seed", inp.seed.is_some()),
        ("--format", inp.format.is_some()),
        ("--checkpoint", inp.checkpoint.is_some()),
        ("--checkpoint-every", inp.checkpoint_every.is_some()),
        ("--resume", inp.resume.is_some()),
    ]
    .into_iter()
    .find(|(_, given)| *given)
    .map(|(f, _)| f)
}

/// The sections file of `from`'s sweep: where its sidecar names it, or beside `from` under the
/// same name (the files moved together), and the one its print describes.
fn sections_file(from: &Path, side: &Value) -> Result<PathBuf> {
    let named = PathBuf::from(side["sections_file"].as_str().unwrap_or_default());
    let (found, _) = find_described(&named, from, &side["sections_csv"]);
    found.ok_or_else(|| {
        bad(
            from,
            format!(
                "has no sections file as its sidecar describes it ({}: missing, or written by another run)",
                named.display()
            ),
        )
    })
}

/// A cell as a number: NaN where it is empty or not one (a diverged row's observables).
fn number(cell: Option<&str>) -> f64 {
    cell.and_then(|c| c.parse().ok()).unwrap_or(f64::NAN)
}

/// The column `name` of a header.
fn column(from: &Path, h: &csv::StringRecord, name: &str) -> Result<usize> {
    h.iter().position(|c| c == name).ok_or_else(|| {
        bad(
            from,
            format!("has no '{name}' column; expected the rows of duffsweep sweep or merge"),
        )
    })
}

/// `duffsweep diagram --from FILE`.
pub(super) fn run(a: &DiagramArgs, from: &Path, t0: Instant) -> Result<()> {
    let png = png_output(a)?;
    if let Some(flag) = sweep_flag(&a.sweep.inputs()) {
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
    let var = Var::parse(a.var.as_deref().unwrap_or("x"))?;
    let param = param_input(&a.param)?;
    let bins = bins(a.bins.as_deref().unwrap_or("2000,1200"))?;
    let y_given = a.y_range.as_deref().map(y_range).transpose()?;
    let side_path = sidecar_path(from);
    let side: Value = std::fs::read_to_string(&side_path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .ok_or_else(|| {
            bad(
                from,
                format!(
                    "has no readable sidecar {} (give the rows of duffsweep sweep or merge, with their .json sidecar)",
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
    let sections = if var.sections() {
        if config["sections"].is_null() {
            return Err(bad(
                from,
                format!(
                    "holds no section points (its sweep ran without --sections); draw --var amplitude or frequency, or sweep with --sections K (--var {})",
                    var.name()
                ),
            ));
        }
        Some(sections_file(from, &side)?)
    } else {
        None
    };
    let meta_path = sidecar_path(&png);
    let mut outs: Vec<(&str, &Path)> = vec![("--output", &png), ("sidecar", &meta_path)];
    if let Some(c) = &a.counts {
        outs.push(("--counts", c));
    }
    let mut ins: Vec<(&str, &Path)> = vec![("--from", from), ("--from", &side_path)];
    if let Some(s) = &sections {
        ins.push(("--from", s));
    }
    check_outputs(&outs, &ins)?;

    // First pass: the parameter's range, the x box.
    let open = |p: &Path| TableReader::open(p).map_err(|e| bad(p, e));
    let mut rows = open(from)?;
    let h = rows.headers().clone();
    let pcol = column(from, &h, param.column())?;
    let (mut lo, mut hi, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0usize);
    for rec in rows.records() {
        let rec = rec.map_err(|e| bad(from, e))?;
        let x = number(rec.get(pcol));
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
    let lyap = !config["lyapunov"].is_null();
    let ycol = match var {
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
        var,
        param: param as usize,
        bins,
        x: (lo, hi),
        y: y_given,
        y_fixed: y_given.is_some(),
        hist: None,
        lyap,
        lyap_y: None,
        lyap_hist: None,
    };

    // Second pass: the rows a chunk at a time, the section points of the same rows beside them.
    let mut rows = open(from)?;
    let mut records = rows.records();
    let mut sec_reader = match &sections {
        Some(p) => {
            let r = open(p)?;
            let sh = r.headers().clone();
            let cols = (column(p, &sh, "row")?, column(p, &sh, var.name())?);
            Some((r, cols))
        }
        None => None,
    };
    let mut sec_records = sec_reader
        .as_mut()
        .map(|(r, c)| (r.records().peekable(), *c));
    let mut first = 0usize;
    let mut total = 0usize;
    loop {
        let mut px = Vec::with_capacity(CHUNK);
        let mut pts = Vec::new();
        let mut lp = Vec::new();
        for rec in records.by_ref().take(CHUNK) {
            let rec = rec.map_err(|e| bad(from, e))?;
            let x = number(rec.get(pcol));
            px.push(x);
            if let Some(c) = ycol {
                pts.push((x, number(rec.get(c))));
            }
            if let Some(c) = lcol {
                lp.push((x, number(rec.get(c))));
            }
        }
        if px.is_empty() {
            break;
        }
        if let (Some((it, (rc, vc))), Some(p)) = (sec_records.as_mut(), &sections) {
            while let Some(rec) = it.next_if(|r| {
                r.as_ref()
                    .map_or(true, |r| number(r.get(*rc)) < (first + px.len()) as f64)
            }) {
                let rec = rec.map_err(|e| bad(p, e))?;
                let row = rec.get(*rc).and_then(|c| c.parse::<usize>().ok());
                match row {
                    Some(r) if r >= first => pts.push((px[r - first], number(rec.get(*vc)))),
                    _ => {
                        return Err(bad(
                            p,
                            format!(
                                "has row {:?} out of order (the rows file is at row {first})",
                                rec.get(*rc).unwrap_or("")
                            ),
                        ))
                    }
                }
            }
        }
        total += px.len();
        acc.add(pts, lcol.map(|_| lp));
        first += px.len();
    }
    if total != n {
        return Err(bad(
            from,
            format!("changed while being read ({n} rows, then {total})"),
        ));
    }
    if let (Some((it, _)), Some(p)) = (sec_records.as_mut(), &sections) {
        if let Some(rec) = it.next() {
            let row = rec.ok().and_then(|r| r.get(0).map(str::to_string));
            return Err(bad(
                p,
                format!(
                    "has crossings of row {} beyond the {n} rows of {} (the files are of two runs)",
                    row.unwrap_or_default(),
                    from.display()
                ),
            ));
        }
    }
    let cut = |h: crate::output::density::Histogram, fixed: bool| {
        if fixed {
            h
        } else {
            h.crop_rows(CROP_PAD)
        }
    };
    let hist = acc.hist.unwrap_or_else(|| {
        crate::output::density::Histogram::new(bins.0, bins.1, (lo, hi), (-1.0, 1.0))
    });
    let main: Vec<Named> = vec![("all".into(), cut(hist, y_given.is_some()), (10, 30, 110))];
    let lower: Vec<Named> = acc
        .lyap_hist
        .map(|h| vec![("lyapunov".into(), cut(h, false), (10, 30, 110))])
        .unwrap_or_default();
    let psi = config["sections"]["phase"].as_f64().unwrap_or(0.0);
    let d = Drawing {
        png: &png,
        counts: a.counts.as_deref(),
        quiet: a.sweep.quiet,
        model,
        param,
        var,
        bins,
        psi,
        params: params_line(config, model, param),
        curves: Vec::new(),
        overlay: None,
    };
    let source = json!({
        "file": from.display().to_string(),
        "csv": side["csv"],
        "sections_file": sections.as_ref().map(|p| p.display().to_string()),
        "sections_csv": sections.as_ref().map(|_| side["sections_csv"].clone()),
    });
    draw(
        d,
        (&main, &lower),
        (config, &side["device"]),
        Some(source),
        t0,
    )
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
