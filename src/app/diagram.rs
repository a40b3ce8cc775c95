//! `duffsweep diagram`: a bifurcation diagram as a density image. The sweep runs as `sweep` does
//! (any backend, chunk by chunk), and each finished chunk's section points (or, for `--var
//! amplitude|frequency`, its rows' observables) go into a 2-D histogram against the swept
//! parameter; no point is kept beyond its chunk, so memory is the histogram's and one chunk's.
//! With `--ramp P` the diagram is drawn twice, up and down the ramp, in two colours (hysteresis).
//! Writes the PNG, its sidecar (`FILE.png.json`) and, with `--counts`, the histogram as CSV.

use crate::app::cli::DiagramArgs;
use crate::config::{Given, SweepConfig};
use crate::engine::backend::{self, Engine};
use crate::engine::grid::Inputs;
use crate::engine::observables::{Observables, SectionPoint, Status};
use crate::engine::sweep::run_sweep;
use crate::error::{Error, Result};
use crate::models::{Input, Model};
use crate::output::density::{
    render_density, write_counts, Curve, DensityPanel, DensityPlot, Histogram, Layer,
};
use crate::output::meta::{sidecar_path, write_json};
use crate::output::paths::check_outputs;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What the y axis shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Var {
    X,
    V,
    X2,
    V2,
    Amplitude,
    Frequency,
}

impl Var {
    const ALL: [(&'static str, Var); 6] = [
        ("x", Var::X),
        ("v", Var::V),
        ("x2", Var::X2),
        ("v2", Var::V2),
        ("amplitude", Var::Amplitude),
        ("frequency", Var::Frequency),
    ];

    fn parse(s: &str) -> Result<Var> {
        Var::ALL
            .iter()
            .find(|(n, _)| *n == s.trim())
            .map(|(_, v)| *v)
            .ok_or_else(|| {
                Error::invalid(
                    "--var",
                    s,
                    "must be one of x, v, x2, v2 (section points), amplitude, frequency",
                )
            })
    }

    pub(super) fn sections(self) -> bool {
        matches!(self, Var::X | Var::V | Var::X2 | Var::V2)
    }

    pub(super) fn name(self) -> &'static str {
        Var::ALL
            .iter()
            .find(|(_, v)| *v == self)
            .map_or("x", |(n, _)| n)
    }

    /// The axis label, in the paper's notation.
    fn label(self, psi: f64) -> String {
        let at = format!(" at the section (force phase {})", phase_text(psi));
        match self {
            Var::X => format!("x{at}"),
            Var::V => format!("ẋ{at}"),
            Var::X2 => format!("x2{at}"),
            Var::V2 => format!("ẋ2{at}"),
            Var::Amplitude => "A (fundamental amplitude of x)".into(),
            Var::Frequency => "Ω (frequency)".into(),
        }
    }

    fn of_point(self, p: &SectionPoint) -> f64 {
        match self {
            Var::X => p.x,
            Var::V => p.v,
            Var::X2 => p.x2,
            Var::V2 => p.v2,
            _ => f64::NAN,
        }
    }

    fn of_row(self, o: &Observables) -> f64 {
        match (self, o.status) {
            (_, Status::Diverged) => f64::NAN,
            (Var::Amplitude, _) => o.amplitude,
            (Var::Frequency, _) => o.frequency,
            _ => f64::NAN,
        }
    }
}

fn phase_text(psi: f64) -> String {
    if psi == 0.0 {
        "0".into()
    } else {
        format!("{:.4}π", psi / std::f64::consts::PI)
    }
}

/// The parameter's symbol, in the paper's notation.
pub(super) fn symbol(i: Input) -> &'static str {
    match i {
        Input::Phi0 => "φ0",
        Input::F0 => "f0",
        Input::OmegaDrive => "Ω (drive)",
        Input::Alpha => "α",
        Input::QInv => "Q⁻¹",
        Input::Beta => "β",
        Input::Omega2 => "ω2",
        Input::Q2Inv => "Q2⁻¹",
        Input::J1 => "J1",
        Input::J2 => "J2",
        Input::X0 => "x0",
        Input::V0 => "v0",
        Input::X2_0 => "x2(0)",
        Input::V2_0 => "v2(0)",
    }
}

/// The input `--param` names (its column or its flag's name).
fn param_input(s: &str) -> Result<Input> {
    let want = s.trim().trim_start_matches("--").replace('-', "_");
    Input::ALL
        .into_iter()
        .find(|i| i.column() == want || i.flag().trim_start_matches("--").replace('-', "_") == want)
        .ok_or_else(|| {
            Error::invalid(
                "--param",
                s,
                format!(
                    "must name an input column: {}",
                    Input::ALL.map(|i| i.column()).join(", ")
                ),
            )
        })
}

/// `--bins NX,NY`.
fn bins(s: &str) -> Result<(usize, usize)> {
    let bad = || {
        Error::invalid(
            "--bins",
            s,
            "must be NX,NY with whole numbers in [16, 8000] (columns, rows)",
        )
    };
    let (a, b) = s.split_once(',').ok_or_else(bad)?;
    let p = |t: &str| -> Result<usize> {
        let v: usize = t.trim().parse().map_err(|_| bad())?;
        if (16..=8000).contains(&v) {
            Ok(v)
        } else {
            Err(bad())
        }
    };
    Ok((p(a)?, p(b)?))
}

/// `--y-range LO:HI` or `--lyapunov-range LO:HI` (`flag`).
fn y_range(flag: &str, s: &str) -> Result<(f64, f64)> {
    let bad = || Error::invalid(flag, s, "must be LO:HI with finite LO < HI");
    let (a, b) = s.split_once(':').ok_or_else(bad)?;
    let lo = crate::config::range::parse_number(flag, a).map_err(|_| bad())?;
    let hi = crate::config::range::parse_number(flag, b).map_err(|_| bad())?;
    if lo.is_finite() && hi.is_finite() && lo < hi {
        Ok((lo, hi))
    } else {
        Err(bad())
    }
}

/// The sidecar of a diagram: `config` and `device` the run's, or with `--from` those of the
/// file's sidecar, and `from` that file (its path and print).
#[derive(Serialize)]
struct DiagramMeta<'a, C, D> {
    program: &'static str,
    version: &'static str,
    build: &'static str,
    command: Vec<String>,
    config: &'a C,
    #[serde(skip_serializing_if = "Option::is_none")]
    from: Option<serde_json::Value>,
    param: &'static str,
    var: Var,
    bins: (usize, usize),
    x_range: (f64, f64),
    y_range: (f64, f64),
    /// The Lyapunov panel's λ range, where there is one.
    #[serde(skip_serializing_if = "Option::is_none")]
    lyapunov_range: Option<(f64, f64)>,
    /// Per layer (`up`/`down` with a ramp, else `all`): points counted and those outside the
    /// y range (or not finite).
    layers: Vec<LayerMeta>,
    device: &'a D,
    wall_time_s: f64,
    counts_file: Option<PathBuf>,
    /// `--overlay`: the theory drawn and its polylines (stable and unstable runs of branches).
    #[serde(skip_serializing_if = "Option::is_none")]
    overlay: Option<OverlayMeta>,
}

#[derive(Serialize)]
pub(super) struct OverlayMeta {
    theory: &'static str,
    stable_runs: usize,
    unstable_runs: usize,
    /// Each drawn polyline: its stability and its (parameter, y) points.
    curves: Vec<OverlayCurve>,
}

#[derive(Serialize)]
struct OverlayCurve {
    stable: bool,
    points: Vec<(f64, f64)>,
}

/// The overlay's colour: red, over the density's blues and greys.
const OVERLAY_COLOUR: (u8, u8, u8) = (215, 40, 40);

/// `--overlay`: the theory whose branches are drawn over the density.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Overlay {
    Hb,
    Periodic,
}

impl Overlay {
    fn name(self) -> &'static str {
        match self {
            Overlay::Hb => "hb",
            Overlay::Periodic => "periodic",
        }
    }
}

/// Checks `--overlay` against the run: the forced model with Ω on the x axis, or a phase-control
/// model with φ0, one value of every other parameter, and a y variable the theory gives.
fn overlay_of(
    a: &DiagramArgs,
    cfg: &SweepConfig,
    param: Input,
    var: Var,
) -> Result<Option<Overlay>> {
    let Some(o) = &a.overlay else {
        return Ok(None);
    };
    let which = match o.trim() {
        "hb" => Overlay::Hb,
        "periodic" => Overlay::Periodic,
        _ => return Err(Error::invalid("--overlay", o, "must be hb or periodic")),
    };
    let bad = |why: String| Err(Error::invalid("--overlay", o, why));
    let forced = cfg.model == Model::Forced;
    if (forced && param != Input::OmegaDrive) || (!forced && param != Input::Phi0) {
        return bad(format!(
            "draws the branches against Ω (forced) or φ0 (phase control): give --param {} (here {} against {})",
            if forced { "omega" } else { "phi0" },
            cfg.model.name(),
            param.column()
        ));
    }
    if !matches!(
        var,
        Var::X | Var::V | Var::X2 | Var::V2 | Var::Amplitude | Var::Frequency
    ) {
        return bad(format!(
            "gives x, v (x2, v2 coupled), amplitude and frequency, not {}",
            var.name()
        ));
    }
    let mut single = vec![Input::F0, Input::Alpha, Input::QInv, Input::Beta];
    if cfg.model == Model::Coupled {
        single.extend([Input::Omega2, Input::Q2Inv, Input::J1, Input::J2]);
    }
    for i in single {
        if cfg.values[i as usize].1.len() != 1 {
            return bad(format!(
                "draws one parameter set's branches: give {} a single value",
                i.flag()
            ));
        }
    }
    if cfg.points.is_some() {
        return bad("takes its parameters from the flags, not --points".into());
    }
    if which == Overlay::Hb && cfg.values[Input::Alpha as usize].1[0] != 1.0 {
        return bad("harmonic balance is written for α = 1 here; use --overlay periodic".into());
    }
    Ok(Some(which))
}

/// The theory's branches as polylines in (Ω or φ0, y): runs of one branch and one stability, each
/// joined to the next point of its branch; stable solid, unstable dashed (under phase control as
/// the closed loop's Floquet multipliers say, `analyze periodic`'s and `analyze hb`'s `stable`).
/// x and v are the state at the section's drive phase ψ: the exact orbit's, integrated from its
/// phase-zero state by ψ/Ω (RK4, 512 steps a period); harmonic balance's A cos(ψ − θ),
/// −AΩ sin(ψ − θ) with θ the lag (φ0 under phase control; x2 with its ψ2 added).
fn overlay_curves(cfg: &SweepConfig, var: Var, x: (f64, f64), which: Overlay) -> Vec<Curve> {
    use crate::analysis::{hb, periodic};
    let g = |i: Input| cfg.values[i as usize].1[0];
    let psi = cfg
        .sections
        .map_or(0.0, |s| s.phase)
        .rem_euclid(std::f64::consts::TAU);
    let grid: Vec<f64> = (0..=200)
        .map(|k| x.0 + (x.1 - x.0) * k as f64 / 200.0)
        .collect();
    // (branch, stable, Ω, y)
    let mut pts: Vec<(usize, bool, f64, f64)> = Vec::new();
    match which {
        Overlay::Periodic => {
            let op = crate::app::edge::orbit_params_of(cfg, 512);
            let mut rows = periodic::curves(&op, &grid, 0.05);
            if cfg.model != Model::Forced {
                // Stable or not under this estimator: the closed loop's multipliers.
                crate::app::analyze::loop_stability(&op, cfg.dt, &mut rows);
            }
            for r in rows {
                let w = r.param;
                let y = match var {
                    Var::Amplitude => r.orbit.amplitude,
                    Var::Frequency => r.orbit.frequency,
                    _ => {
                        let y = orbit_state_at(cfg, r.orbit.y0, r.orbit.frequency, psi);
                        match var {
                            Var::X => y[0],
                            Var::V => y[1],
                            Var::X2 => y[2],
                            _ => y[3],
                        }
                    }
                };
                pts.push((r.branch, r.stable, w, y));
            }
        }
        Overlay::Hb if cfg.model == Model::Forced => {
            let fp = hb::ForcedParams {
                f0: g(Input::F0),
                q_inv: g(Input::QInv),
                beta_tilde: 0.75 * g(Input::Beta),
            };
            for r in hb::forced_curves(&fp, &grid, 0.05) {
                let (w, a) = (r.param, r.amplitude);
                let lag = fp.lag(w, a);
                let y = match var {
                    Var::Amplitude => a,
                    Var::Frequency => w,
                    Var::X => a * (psi - lag).cos(),
                    _ => -a * w * (psi - lag).sin(),
                };
                pts.push((r.branch, r.stable, w, y));
            }
        }
        Overlay::Hb => {
            // Phase control: x1 = A cos(Ωt − φ0), x2 = A2 cos(Ωt − φ0 + ψ2) against the force
            // f0 cos Ωt; stable as the closed loop judges each point's exact orbit.
            let op = crate::app::edge::orbit_params_of(cfg, 512);
            let rows = crate::app::analyze::hb_rows(&op, &grid, 0.05, cfg.dt, true, true);
            for r in rows {
                let (phi0, w, a) = (r.param, r.frequency, r.amplitude);
                let (a2, psi2) = (r.amplitude2.unwrap_or(0.0), r.psi2.unwrap_or(0.0));
                let th = psi - phi0;
                let y = match var {
                    Var::Amplitude => a,
                    Var::Frequency => w,
                    Var::X => a * th.cos(),
                    Var::V => -a * w * th.sin(),
                    Var::X2 => a2 * (th + psi2).cos(),
                    _ => -a2 * w * (th + psi2).sin(),
                };
                pts.push((r.branch, r.stable, phi0, y));
            }
        }
    }
    let mut out = Vec::new();
    let mut k = 0;
    while k < pts.len() {
        let (b, st) = (pts[k].0, pts[k].1);
        let mut line = Vec::new();
        while k < pts.len() && pts[k].0 == b && pts[k].1 == st {
            line.push((pts[k].2, pts[k].3));
            k += 1;
        }
        if k < pts.len() && pts[k].0 == b {
            line.push((pts[k].2, pts[k].3));
        }
        out.push(Curve {
            points: line,
            dashed: !st,
            color: OVERLAY_COLOUR,
        });
    }
    out
}

/// The state (x, v, x2, v2) at the force's phase ψ of the orbit through `y0` at phase zero, of
/// frequency `omega`: on an exact orbit the force is f0 cos(Ωt) from there, under phase control
/// too (the shooting's orbits are phase-locked), so the kernels' RK4 step in f64 carries it over
/// ψ/Ω, 512 steps a period.
fn orbit_state_at(cfg: &SweepConfig, y0: [f64; 4], omega: f64, psi: f64) -> [f64; 4] {
    use crate::kernels::stepper::{rk4_step, Mech};
    // The run's parameters (one value each); the force is given, so Ω and φ0 do not enter.
    let inp = crate::engine::grid::chunk_inputs(cfg, 0, 1)[0];
    let p = crate::engine::grid::traj_params::<f64>(&inp);
    let coupled = cfg.model == Model::Coupled;
    let t_end = psi / omega;
    let n = ((512.0 * psi / std::f64::consts::TAU).ceil() as usize).max(1);
    let h = t_end / n as f64;
    let mut m = Mech {
        x: y0[0],
        v: y0[1],
        x2: if coupled { y0[2] } else { 0.0 },
        v2: if coupled { y0[3] } else { 0.0 },
    };
    for k in 0..n {
        let t = k as f64 * h;
        let c = |s: f64| (omega * s).cos();
        m = rk4_step(&p, coupled, h, m, c(t), c(t + 0.5 * h), c(t + h));
    }
    [m.x, m.v, m.x2, m.v2]
}

#[derive(Serialize)]
struct LayerMeta {
    name: String,
    points: u64,
    outside: u64,
    max_count: u64,
}

/// Default section count of a diagram of section points.
pub const DEFAULT_SECTIONS: &str = "64";
/// Fraction of the first chunk's y span added on each side when the y range is automatic (it
/// doubles towards later points outside, and is cut to the occupied rows at the end).
const Y_PAD: f64 = 0.25;
/// Margin kept around the occupied rows when an automatic range is cut.
const CROP_PAD: f64 = 0.03;

/// Accumulates one sweep's points into a histogram whose y range, unless given, starts as the
/// first chunk's span (padded) and doubles towards any later point outside it.
pub(super) struct Accumulator {
    pub(super) var: Var,
    pub(super) param: usize,
    pub(super) bins: (usize, usize),
    pub(super) x: (f64, f64),
    pub(super) y: Option<(f64, f64)>,
    /// `--y-range` given: points outside it are counted as outside, else the range grows.
    pub(super) y_fixed: bool,
    /// `--lyapunov-range` given: the same for the Lyapunov panel.
    pub(super) lyap_fixed: bool,
    pub(super) hist: Option<Histogram>,
    /// With `--lyapunov`: each row's exponent against the parameter (rows `LYAP_ROWS`), its
    /// range from the first chunk unless shared from an earlier pass.
    pub(super) lyap: bool,
    pub(super) lyap_y: Option<(f64, f64)>,
    pub(super) lyap_hist: Option<Histogram>,
}

/// Rows of the Lyapunov panel's histogram.
const LYAP_ROWS: usize = 240;

impl Accumulator {
    fn points(
        &self,
        inputs: &[Inputs],
        obs: &[Observables],
        sec: &[Vec<SectionPoint>],
    ) -> Vec<(f64, f64)> {
        let mut out = Vec::new();
        for (r, inp) in inputs.iter().enumerate() {
            let px = inp[self.param];
            if self.var.sections() {
                out.extend(sec[r].iter().map(|p| (px, self.var.of_point(p))));
            } else {
                out.push((px, self.var.of_row(&obs[r])));
            }
        }
        out
    }

    fn chunk(&mut self, inputs: &[Inputs], obs: &[Observables], sec: &[Vec<SectionPoint>]) {
        let pts = self.points(inputs, obs, sec);
        let lyap = self.lyap.then(|| {
            inputs
                .iter()
                .zip(obs)
                .map(|(inp, o)| (inp[self.param], o.lyapunov.unwrap_or(f64::NAN)))
                .collect()
        });
        self.add(pts, lyap);
    }

    /// One chunk's (parameter, y) points, and with `--lyapunov` its rows' (parameter, λ).
    pub(super) fn add(&mut self, pts: Vec<(f64, f64)>, lyap: Option<Vec<(f64, f64)>>) {
        if self.hist.is_none() {
            let y = self.y.unwrap_or_else(|| auto_range(&pts));
            self.y = Some(y);
            self.hist = Some(Histogram::new(self.bins.0, self.bins.1, self.x, y));
        }
        put(self.hist.as_mut().expect("made above"), self.y_fixed, pts);
        if let Some(lp) = lyap {
            if self.lyap_hist.is_none() {
                let y = self.lyap_y.unwrap_or_else(|| auto_range(&lp));
                self.lyap_y = Some(y);
                self.lyap_hist = Some(Histogram::new(self.bins.0, LYAP_ROWS, self.x, y));
            }
            put(
                self.lyap_hist.as_mut().expect("made above"),
                self.lyap_fixed,
                lp,
            );
        }
    }
}

/// Adds `pts` to `h`: outside a `fixed` range counted as outside, else the range grows.
fn put(h: &mut Histogram, fixed: bool, pts: Vec<(f64, f64)>) {
    for (x, y) in pts {
        if fixed {
            h.add(x, y);
        } else {
            h.add_growing(x, y);
        }
    }
}

/// The finite y values' span, padded by [`Y_PAD`] (±1 around a single value; [−1, 1] if none).
fn auto_range(pts: &[(f64, f64)]) -> (f64, f64) {
    let (lo, hi) = pts
        .iter()
        .map(|p| p.1)
        .filter(|y| y.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
            (a.min(y), b.max(y))
        });
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let w = hi - lo;
    if w > 1e-12 * lo.abs().max(1.0) {
        (lo - Y_PAD * w, hi + Y_PAD * w)
    } else {
        (lo - 1.0, hi + 1.0)
    }
}

/// A layer's name, histogram and colour.
pub(super) type Named = (String, Histogram, (u8, u8, u8));

/// A validated `duffsweep diagram` command line.
struct Request {
    draw: DrawFlags,
    cfg: SweepConfig,
    /// The parameter's range (the x box).
    x: (f64, f64),
    overlay: Option<Overlay>,
}

/// The flags of what is drawn, run or file alike: `-o FILE.png`, `--var`, `--param`, `--bins`,
/// `--y-range`, `--lyapunov-range`.
pub(super) struct DrawFlags {
    pub(super) png: PathBuf,
    pub(super) var: Var,
    pub(super) param: Input,
    pub(super) bins: (usize, usize),
    pub(super) y_given: Option<(f64, f64)>,
    pub(super) lyap_given: Option<(f64, f64)>,
}

/// Checks the flags of what is drawn (`DrawFlags`), each problem bad input naming its flag.
pub(super) fn draw_flags(a: &DiagramArgs) -> Result<DrawFlags> {
    let png = png_output(a)?;
    let var = Var::parse(a.var.as_deref().unwrap_or("x"))?;
    let param = param_input(&a.param)?;
    let bins = bins(a.bins.as_deref().unwrap_or("2000,1200"))?;
    let y_given = a
        .y_range
        .as_deref()
        .map(|s| y_range("--y-range", s))
        .transpose()?;
    let lyap_given = a
        .lyapunov_range
        .as_deref()
        .map(|s| y_range("--lyapunov-range", s))
        .transpose()?;
    Ok(DrawFlags {
        png,
        var,
        param,
        bins,
        y_given,
        lyap_given,
    })
}

/// `-o FILE.png`: the image to write.
fn png_output(a: &DiagramArgs) -> Result<PathBuf> {
    let png =
        a.sweep.output.clone().ok_or_else(|| {
            Error::flag_only("--output", "is needed: the PNG to write (-o FILE.png)")
        })?;
    if png.extension().and_then(|e| e.to_str()) != Some("png") {
        return Err(Error::invalid(
            "--output",
            png.display(),
            "must name a .png file",
        ));
    }
    Ok(png)
}

/// Checks the flags, every problem bad input naming its flag.
fn request(a: &DiagramArgs) -> Result<Request> {
    let draw = draw_flags(a)?;
    let (var, param) = (draw.var, draw.param);
    if let (Some(s), false) = (&a.lyapunov_range, a.sweep.lyapunov) {
        return Err(Error::invalid(
            "--lyapunov-range",
            s,
            "sets the Lyapunov panel's range, which needs --lyapunov",
        ));
    }
    if let Some(m) = &a.sweep.meta {
        return Err(Error::invalid(
            "--meta",
            m.display(),
            "diagram writes its sidecar next to the PNG (FILE.png.json); leave it out",
        ));
    }
    if let Some(s) = &a.sweep.sections_out {
        return Err(Error::invalid(
            "--sections-out",
            s.display(),
            "diagram keeps no section file (use sweep --sections for one); leave it out",
        ));
    }
    if a.sweep.shard.is_some() || a.sweep.shard_from_env {
        return Err(Error::flag_only(
            if a.sweep.shard_from_env {
                "--shard-from-env"
            } else {
                "--shard"
            },
            "is for sweep: a diagram draws a whole sweep; run the shards with sweep --shard I/N --sections K, merge them, and draw the merged file with diagram --from FILE",
        ));
    }
    let mut inp = a.sweep.inputs();
    inp.refuse(
        "diagram",
        crate::app::cli::NOT_TAKEN_BY_DIAGRAM,
        "it draws the sweep as a PNG (-o) with its sidecar FILE.png.json (for a file of rows or a checkpointed run, run sweep and draw its file with diagram --from FILE)",
    )?;
    inp.output = None;
    inp.meta = None;
    if var.sections() && inp.sections.is_none() {
        inp.sections = Some(Given::Text(DEFAULT_SECTIONS.into()));
    }
    if !var.sections() {
        for (flag, g) in [
            ("--sections", &inp.sections),
            ("--section-phase", &inp.section_phase),
            ("--t-transient", &inp.t_transient),
        ] {
            if g.is_some() {
                return Err(Error::flag_only(
                    flag,
                    format!(
                        "is for section points; --var {} takes one point per row",
                        var.name()
                    ),
                ));
            }
        }
    }
    let cfg = SweepConfig::from_inputs(&inp)?;
    if !cfg.model.uses(param) {
        return Err(Error::invalid(
            "--param",
            &a.param,
            format!(
                "the {} model does not use {}",
                cfg.model.name(),
                param.column()
            ),
        ));
    }
    if matches!(var, Var::X2 | Var::V2) && cfg.model != Model::Coupled {
        return Err(Error::invalid(
            "--var",
            var.name(),
            "x2 and v2 exist in the coupled model only",
        ));
    }
    let (lo, hi) = param_values(&cfg, param)
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    if !(hi > lo) {
        return Err(Error::invalid(
            "--param",
            &a.param,
            format!(
                "{} takes a single value here; give it a range (e.g. {} 0.2:0.5:301)",
                param.column(),
                param.flag()
            ),
        ));
    }
    let overlay = overlay_of(a, &cfg, param, var)?;
    Ok(Request {
        draw,
        cfg,
        x: (lo, hi),
        overlay,
    })
}

/// The layers' colours: one sweep's, a ramp's way up and its way down.
pub(super) const ALL_COLOUR: (u8, u8, u8) = (10, 30, 110);
pub(super) const UP_COLOUR: (u8, u8, u8) = (20, 60, 200);
pub(super) const DOWN_COLOUR: (u8, u8, u8) = (200, 30, 30);

/// Runs the sweep (once, or a ramp's two directions) into the main layers and, with
/// `--lyapunov`, the Lyapunov panel's layers, each panel's layers in one box.
fn accumulate(r: &Request, engine: &mut Engine) -> Result<(Vec<Named>, Vec<Named>)> {
    let cfg = &r.cfg;
    let passes: Vec<(&str, SweepConfig, (u8, u8, u8))> = match cfg.ramp {
        None => vec![("all", cfg.clone(), ALL_COLOUR)],
        Some(ramp) => {
            let mut up = cfg.clone();
            let mut down = cfg.clone();
            up.ramp = Some(crate::config::Ramp {
                down: false,
                ..ramp
            });
            down.ramp = Some(crate::config::Ramp { down: true, ..ramp });
            vec![("up", up, UP_COLOUR), ("down", down, DOWN_COLOUR)]
        }
    };
    // A ramp's two layers share one box: not cut to their occupied rows.
    let cut = |h: Histogram, fixed: bool| cropped(h, fixed || cfg.ramp.is_some());
    let (mut main, mut lower): (Vec<Named>, Vec<Named>) = (Vec::new(), Vec::new());
    let (mut y_shared, mut lyap_shared) = (r.draw.y_given, r.draw.lyap_given);
    for (name, c, colour) in passes {
        let mut acc = Accumulator {
            var: r.draw.var,
            param: r.draw.param as usize,
            bins: r.draw.bins,
            x: r.x,
            y: y_shared,
            y_fixed: r.draw.y_given.is_some(),
            hist: None,
            lyap: cfg.lyapunov.is_some(),
            lyap_fixed: r.draw.lyap_given.is_some(),
            lyap_y: lyap_shared,
            lyap_hist: None,
        };
        run_sweep(&c, engine, |(inputs, obs, sec)| {
            acc.chunk(&inputs, &obs, &sec);
            Ok(())
        })?;
        let h = acc
            .hist
            .unwrap_or_else(|| Histogram::new(r.draw.bins.0, r.draw.bins.1, r.x, (-1.0, 1.0)));
        let h = cut(h, r.draw.y_given.is_some());
        // A later pass (a ramp's way down) starts from this one's final ranges.
        y_shared = Some(h.y);
        lyap_shared = acc.lyap_hist.as_ref().map(|l| l.y);
        main.push((name.to_string(), h, colour));
        if let Some(lh) = acc.lyap_hist {
            let lname = if name == "all" {
                "lyapunov".to_string()
            } else {
                format!("lyapunov-{name}")
            };
            lower.push((lname, cut(lh, r.draw.lyap_given.is_some()), colour));
        }
    }
    one_box(&mut main);
    one_box(&mut lower);
    Ok((main, lower))
}

/// An automatic range's histogram cut to its occupied rows (with a margin); `keep`: as it is
/// (a range given, or shared with other layers).
pub(super) fn cropped(h: Histogram, keep: bool) -> Histogram {
    if keep {
        h
    } else {
        h.crop_rows(CROP_PAD)
    }
}

/// A ramp's layers in one box: the earlier passes' on the last one's range (which holds them).
fn one_box(layers: &mut [Named]) {
    if let Some(y) = layers.last().map(|l| l.1.y) {
        for (_, h, _) in layers.iter_mut() {
            if h.y != y {
                *h = h.rebin_rows(y);
            }
        }
    }
}

/// The drawing's view of named layers.
fn layers_of(named: &[Named]) -> Vec<Layer<'_>> {
    named
        .iter()
        .map(|(n, h, c)| Layer {
            hist: h,
            color: *c,
            name: n,
        })
        .collect()
}

/// `duffsweep diagram`.
pub fn run(a: &DiagramArgs) -> anyhow::Result<()> {
    let t0 = Instant::now();
    if let Some(from) = &a.from {
        return Ok(super::diagram_from::run(a, from, t0)?);
    }
    let r = request(a)?;
    let (cfg, var, param, bins) = (&r.cfg, r.draw.var, r.draw.param, r.draw.bins);
    let meta_path = sidecar_path(&r.draw.png);
    let mut outs: Vec<(&str, &Path)> = vec![("--output", &r.draw.png), ("sidecar", &meta_path)];
    if let Some(c) = &a.counts {
        outs.push(("--counts", c));
    }
    let mut ins: Vec<(&str, &Path)> = Vec::new();
    if let Some(p) = &cfg.points {
        ins.push(("--points", &p.file));
    }
    check_outputs(&outs, &ins)?;
    let (mut engine, dev) = backend::select(cfg)?;
    if !cfg.quiet {
        crate::note!(
            "duffsweep diagram: {} trajectories × {} steps on {} ({}): {}",
            cfg.n_trajectories() * if cfg.ramp.is_some() { 2 } else { 1 },
            cfg.total_steps(),
            dev.backend,
            dev.name,
            dev.reason
        );
    }
    let (main, lower) = accumulate(&r, &mut engine)?;
    let curves = r
        .overlay
        .map(|o| overlay_curves(cfg, var, r.x, o))
        .unwrap_or_default();
    let overlay = r.overlay.map(|o| OverlayMeta {
        theory: o.name(),
        stable_runs: curves.iter().filter(|c| !c.dashed).count(),
        unstable_runs: curves.iter().filter(|c| c.dashed).count(),
        curves: curves
            .iter()
            .map(|c| OverlayCurve {
                stable: !c.dashed,
                points: c.points.clone(),
            })
            .collect(),
    });
    let d = Drawing {
        png: &r.draw.png,
        counts: a.counts.as_deref(),
        quiet: cfg.quiet,
        model: cfg.model,
        param,
        var,
        bins,
        psi: cfg.sections.map_or(0.0, |s| s.phase),
        params: params_line(cfg, param),
        curves,
        overlay,
    };
    draw(d, (&main, &lower), (cfg, &dev), None, t0)?;
    Ok(())
}

/// What a drawing needs beside its layers: from the sweep's flags, or from a file's sidecar
/// (`diagram --from`).
pub(super) struct Drawing<'a> {
    pub(super) png: &'a Path,
    pub(super) counts: Option<&'a Path>,
    pub(super) quiet: bool,
    pub(super) model: Model,
    pub(super) param: Input,
    pub(super) var: Var,
    pub(super) bins: (usize, usize),
    /// The section's phase ψ, for the axis label.
    pub(super) psi: f64,
    /// The figure's second line: the run's fixed parameters.
    pub(super) params: String,
    pub(super) curves: Vec<Curve>,
    pub(super) overlay: Option<OverlayMeta>,
}

/// Renders the layers (the main panel's and, with `--lyapunov`, the lower panel's) into the PNG,
/// writes `--counts` and the sidecar: `config` and `device` as the run (or the file's sidecar)
/// has them, `from` the file drawn with `--from`.
pub(super) fn draw<C: Serialize, D: Serialize>(
    d: Drawing,
    (main, lower): (&[Named], &[Named]),
    (config, device): (&C, &D),
    from: Option<serde_json::Value>,
    t0: Instant,
) -> Result<()> {
    let (var, param, bins) = (d.var, d.param, d.bins);
    let panels = [
        (main, "points", "y range"),
        (lower, "exponents", "Lyapunov range"),
    ];
    for (layers, what, range) in panels {
        for (n, h, _) in layers.iter().filter(|l| l.1.outside > 0 && !d.quiet) {
            crate::note!(
                "duffsweep diagram: {} of {} {what} ({n}) fell outside the {range} [{}, {}] \
                 or were not finite",
                h.outside,
                h.total,
                h.y.0,
                h.y.1,
            );
        }
    }
    let plot = DensityPlot {
        title: format!(
            "{} model: {} against {}",
            d.model.name(),
            if var.sections() {
                "Poincaré section"
            } else {
                var.name()
            },
            symbol(param)
        ),
        params: d.params,
        x_label: symbol(param).to_string(),
        main: DensityPanel {
            y_label: var.label(d.psi),
            layers: layers_of(main),
            curves: d.curves,
        },
        lower: (!lower.is_empty()).then(|| DensityPanel {
            y_label: "λ (largest Lyapunov exponent)".into(),
            layers: layers_of(lower),
            curves: Vec::new(),
        }),
        size: (bins.0 as u32, bins.1 as u32),
        lower_height: LYAP_ROWS as u32,
    };
    render_density(&plot, d.png)?;
    if let Some(cp) = d.counts {
        let all: Vec<Layer> = layers_of(main)
            .into_iter()
            .chain(layers_of(lower))
            .collect();
        write_counts(&all, param.column(), cp)?;
    }
    let meta = DiagramMeta {
        program: "duffsweep",
        version: env!("CARGO_PKG_VERSION"),
        build: crate::output::meta::BUILD_ID,
        command: std::env::args().collect(),
        config,
        from,
        param: param.column(),
        var,
        bins,
        x_range: main[0].1.x,
        y_range: main[0].1.y,
        lyapunov_range: lower.first().map(|l| l.1.y),
        layers: main
            .iter()
            .chain(lower)
            .map(|(n, h, _)| LayerMeta {
                name: n.clone(),
                points: h.total,
                outside: h.outside,
                max_count: h.counts.iter().copied().max().unwrap_or(0),
            })
            .collect(),
        device,
        wall_time_s: t0.elapsed().as_secs_f64(),
        counts_file: d.counts.map(Path::to_path_buf),
        overlay: d.overlay,
    };
    write_json(&sidecar_path(d.png), &meta)
}

/// Every value the parameter takes in the sweep (its range, or its `--points` column).
fn param_values(cfg: &SweepConfig, param: Input) -> Vec<f64> {
    if let Some(p) = &cfg.points {
        if let Some(c) = p.columns.iter().position(|&i| i == param) {
            return p.rows.iter().map(|r| r[c]).collect();
        }
    }
    cfg.values[param as usize].1.clone()
}

/// The fixed parameters of the run, for the figure's second line.
fn params_line(cfg: &SweepConfig, param: Input) -> String {
    let values: Vec<Vec<f64>> = cfg.values.iter().map(|(_, v)| v.clone()).collect();
    let sections = cfg.sections.map(|s| (s.k as u64, s.t_transient));
    params_text(cfg.model, param, &values, sections, (cfg.dt, cfg.t_end))
}

/// The figure's second line: the fixed parameters (`values` per input, in `Input::ALL` order),
/// the starts per value, the sections (K, from t) and the step and length of the run.
pub(super) fn params_text(
    model: Model,
    param: Input,
    values: &[Vec<f64>],
    sections: Option<(u64, f64)>,
    (dt, t_end): (f64, f64),
) -> String {
    let mut parts: Vec<String> = Input::ALL[..Input::X0 as usize]
        .iter()
        .filter(|&&i| i != param && model.uses(i))
        .map(|&i| {
            let v = &values[i as usize];
            if v.len() == 1 {
                format!("{} = {}", symbol(i), v[0])
            } else {
                format!("{}: {} values", symbol(i), v.len())
            }
        })
        .collect();
    let starts: usize = values[Input::X0 as usize..]
        .iter()
        .map(|v| v.len())
        .product();
    parts.push(format!("{starts} starts per value"));
    if let Some((k, t)) = sections {
        parts.push(format!("last {k} sections after t = {t:.1}"));
    }
    parts.push(format!("dt = {dt}, t-end = {t_end}"));
    parts.join(", ")
}
