//! Command-line interface: the clap derive types (the only ones in the crate), the config's
//! choices as clap values, and the conversion of `sweep`'s flags into raw config inputs.

use crate::config::{
    BackendChoice, Choice, Given, Method, Precision, SweepInputs, TableFormat, SHARD_UNKNOWN,
};
use crate::models::{Input, Model};
use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "duffsweep",
    version = concat!(env!("CARGO_PKG_VERSION"), " (build ", env!("DUFFSWEEP_BUILD"), ")"),
    about = "Ensembles of self-sustained and forced Duffing oscillators on the GPU or CPU"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Integrate the Cartesian product of the given ranges and write one CSV row per trajectory.
    Sweep(Box<SweepCommand>),
    /// List the GPU adapters wgpu sees and say which backend `auto` would pick.
    Info,
    /// Measure trajectory-steps per second per model × backend × precision.
    Bench(BenchArgs),
    /// Theory to check the numerics against (harmonic balance, multiple scales, backbone, gap,
    /// exact periodic orbits) and analyses of a sweep's rows or a box of starts (attractors,
    /// basin boundary, edge states, critical shocks, decay rates). Each writes a table.
    #[command(subcommand)]
    Analyze(Box<AnalyzeCommand>),
    /// Regenerate the paper's figures (CSV of every series, PNG, SVG) and fig-check.csv.
    Reproduce(ReproduceArgs),
    /// Join the shards of one sweep (`sweep --shard I/N`) into the CSV the whole sweep writes.
    Merge(MergeArgs),
    /// A bifurcation diagram: the section points (or A, Ω) of a sweep against one swept
    /// parameter, as a density image (PNG, log colour scale), in bounded memory.
    #[command(
        mut_arg("output", |a| a.help("The PNG to write (its sidecar FILE.png.json beside it)")),
        mut_args(|a| hide_not_taken(a, NOT_TAKEN_BY_DIAGRAM))
    )]
    Diagram(Box<DiagramArgs>),
    /// Basins: attractors and their basin fractions continued along one parameter (continue),
    /// and a basin map at full resolution by refining only its boundary (refine).
    #[command(subcommand)]
    Basins(Box<BasinsCommand>),
}

/// The sweep flags that each subcommand running sweeps of its own does not take, in groups:
/// hidden from its `--help` ([`hide_not_taken`]) and refused when given (`SweepInputs::refuse`,
/// which the subcommand calls first). `--shard` stands for `--shard-from-env` and
/// `--shard-count` too.
pub type NotTaken = &'static [&'static [&'static str]];

/// What only `sweep` writes: the sidecar where asked, the format apart from the name, the
/// sections file, checkpoints, shards.
const SWEEP_FILES: &[&str] = &[
    "--meta",
    "--format",
    "--sections-out",
    "--checkpoint",
    "--checkpoint-every",
    "--resume",
    "--shard",
];
/// A ramp through one parameter.
const RAMP: &[&str] = &["--ramp", "--ramp-down"];
/// Poincaré sections and the Lyapunov exponent.
const SECTIONS: &[&str] = &[
    "--sections",
    "--section-phase",
    "--t-transient",
    "--lyapunov",
];

/// `diagram` (running its sweep).
pub const NOT_TAKEN_BY_DIAGRAM: NotTaken = &[SWEEP_FILES];
/// `basins refine`.
pub const NOT_TAKEN_BY_REFINE: NotTaken = &[
    SWEEP_FILES,
    RAMP,
    SECTIONS,
    &["--sample", "--seed", "--points"],
];
/// `basins continue`.
pub const NOT_TAKEN_BY_CONTINUE: NotTaken = &[SWEEP_FILES, RAMP, SECTIONS, &["--points"]];
/// `analyze edge` and `analyze shock` (f64 always: `--precision`, hidden, takes only f64).
pub const NOT_TAKEN_BY_BOX: NotTaken = &[SWEEP_FILES, RAMP, SECTIONS];
/// `analyze decay` (f64 on the CPU always).
pub const NOT_TAKEN_BY_DECAY: NotTaken =
    &[SWEEP_FILES, RAMP, SECTIONS, &["--backend", "--precision"]];

/// `a` hidden from the help where it is one of the flags `not_taken`.
fn hide_not_taken(a: clap::Arg, not_taken: NotTaken) -> clap::Arg {
    let hidden = a.get_long().is_some_and(|long| {
        not_taken.iter().flat_map(|g| g.iter()).any(|f| {
            let f = f.trim_start_matches('-');
            long == f || (f == "shard" && long.starts_with("shard-"))
        })
    });
    if hidden {
        a.hide(true)
    } else {
        a
    }
}

#[derive(Subcommand, Debug)]
pub enum BasinsCommand {
    /// Continue attractors and basin fractions along --param (its range, in order), from the box
    /// of starts that the initial-condition ranges (or --sample) give.
    #[command(mut_args(|a| hide_not_taken(a, NOT_TAKEN_BY_CONTINUE)))]
    Continue(Box<ContinueArgs>),
    /// A basin map at full resolution by adaptive refinement of the boundary: coarse nodes
    /// first, then only the squares whose corners differ, halving the spacing down to the grid.
    #[command(
        mut_arg("output", |a| a.help("The map to write: FILE.bin, one label byte per grid node (its sidecar FILE.bin.json says how to read it)")),
        mut_args(|a| hide_not_taken(a, NOT_TAKEN_BY_REFINE))
    )]
    Refine(Box<RefineArgs>),
}

#[derive(Args, Debug, Default)]
pub struct RefineArgs {
    /// The sweep (its flags: one parameter set, two initial conditions as start:stop:count; -o
    /// is the labels file, with its sidecar FILE.json).
    #[command(flatten)]
    pub sweep: SweepArgs,
    /// The coarse spacing in grid cells, a power of two dividing count − 1 [default: 32].
    #[arg(long)]
    pub coarse: Option<String>,
    /// Relative tolerance of the coarse clustering, as for `analyze attractors` [default: 1e-3].
    #[arg(long, allow_hyphen_values = true)]
    pub tol: Option<String>,
    /// Also draw the map to this PNG.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

#[derive(Args, Debug, Default)]
pub struct ContinueArgs {
    /// The sweep (its flags; -o is the continuation's CSV: one row per value × attractor).
    #[command(flatten)]
    pub sweep: SweepArgs,
    /// The parameter continued (phi0, omega, alpha, f0, q-inv, beta, omega2, q2-inv, j1, j2).
    #[arg(long)]
    pub param: String,
    /// Trajectories of each attractor run on from one value to the next [default: 16].
    #[arg(long)]
    pub seeds: Option<String>,
    /// Relative tolerance of the clustering, as for `analyze attractors` [default: 1e-3].
    #[arg(long, allow_hyphen_values = true)]
    pub tol: Option<String>,
    /// Largest relative distance in (Ω, A, A2, lag/π) at which an attractor continues one of the
    /// previous value [default: 0.25].
    #[arg(long = "match-threshold", allow_hyphen_values = true)]
    pub match_threshold: Option<String>,
    /// Also write the tipping probabilities between consecutive values to this CSV.
    #[arg(long)]
    pub tipping: Option<PathBuf>,
    /// Draw the stacked fractions and the attractors' A against the parameter to STEM.png/.svg.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// With --plot, forced model: draw the exact periodic orbits of `analyze periodic` over the
    /// attractors' A (stable solid, unstable dashed: the saddle between the basins).
    #[arg(long)]
    pub overlay: Option<String>,
    /// Record every crossing of the force's phase zero and report each attractor's convergence
    /// times and its finite-time basin stability: the share of the box within --conv-tol of it
    /// by this time.
    #[arg(long = "t-basin", value_name = "T")]
    pub t_basin: Option<String>,
    /// Relative distance of a section point from the attractor's that counts as converged
    /// [default: 1e-3].
    #[arg(long = "conv-tol", allow_hyphen_values = true)]
    pub conv_tol: Option<String>,
    /// The minimal critical shock of every attractor at every value, bisected along D directions
    /// as `analyze shock` does, from a member's final state: columns `min_shock` and `tips_to`.
    #[arg(long, value_name = "D")]
    pub shock: Option<String>,
    /// Bisection tolerance of `--shock` (scaled units) [default: 1e-3].
    #[arg(long = "shock-eps", allow_hyphen_values = true)]
    pub shock_eps: Option<String>,
    /// Rounds of refinement of `--shock` around the best direction, as `analyze shock --refine`
    /// [default: 0].
    #[arg(long = "shock-refine", allow_hyphen_values = true)]
    pub shock_refine: Option<String>,
}

#[derive(Args, Debug, Default)]
pub struct DiagramArgs {
    /// The sweep (its flags; -o is the PNG to write, its sidecar FILE.png.json).
    #[command(flatten)]
    pub sweep: SweepArgs,
    /// The swept input on the x axis (a column name, e.g. f0, phi0, omega_drive, alpha).
    #[arg(long)]
    pub param: String,
    /// The y axis: x, v, x2, v2 (section points; --sections K, default 64) or amplitude,
    /// frequency (one point per row) [default: x].
    #[arg(long)]
    pub var: Option<String>,
    /// Histogram columns and rows, NX,NY [default: 2000,1200].
    #[arg(long)]
    pub bins: Option<String>,
    /// The y range LO:HI; points outside are counted, not drawn [default: the first chunk's
    /// span, padded by a quarter, its span doubled towards any later point outside it]. The main
    /// panel's; the Lyapunov panel's is --lyapunov-range.
    #[arg(long = "y-range", allow_hyphen_values = true)]
    pub y_range: Option<String>,
    /// The Lyapunov panel's λ range LO:HI (with exponents to draw), e.g. -0.2:0.3 to compare
    /// diagrams on one scale; exponents outside are counted, not drawn [default: as --y-range's].
    #[arg(
        long = "lyapunov-range",
        value_name = "LO:HI",
        allow_hyphen_values = true
    )]
    pub lyapunov_range: Option<String>,
    /// Also write the histogram's non-empty bins as CSV (layer, parameter, variable, count).
    #[arg(long)]
    pub counts: Option<PathBuf>,
    /// Draw a theory's branches over the density, stable solid and unstable dashed: `periodic`
    /// (exact orbits and their Floquet multipliers) or `hb` (harmonic balance). The forced model
    /// against --param omega, with --var x, v, amplitude or frequency.
    #[arg(long, value_name = "hb|periodic")]
    pub overlay: Option<String>,
    /// Draw the rows already in FILE (a sweep's or merge's CSV or Parquet, with its .json
    /// sidecar; section points from the sections file it names) instead of running a sweep:
    /// the sweep's flags are the file's (of them only -o, --quiet and --lyapunov, a check that
    /// the rows have their exponents, apply); --param, --var, --bins, --y-range, --lyapunov-range,
    /// --counts too.
    #[arg(long, value_name = "FILE")]
    pub from: Option<PathBuf>,
}

#[derive(Args, Debug)]
pub struct MergeArgs {
    /// The shards' files (CSV or Parquet), or folders holding them (with their .json sidecars).
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Output file (default: stdout, CSV), with the whole sweep's sidecar OUTPUT.json beside it;
    /// .parquet writes Parquet.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// The output's format [default: by -o's extension]; it must agree with a .csv or
    /// .parquet name.
    #[arg(long, value_enum)]
    pub format: Option<TableFormat>,
    /// Where the shards' sections files (sweeps with --sections) are joined [default: OUTPUT
    /// with .sections.csv, or .sections.parquet for Parquet; with the rows on stdout, not joined
    /// unless given]. Parquet if it ends in .parquet or .pq, else CSV.
    #[arg(long)]
    pub sections_out: Option<PathBuf>,
    /// No summary line (shards, rows, where they went) on stderr.
    #[arg(long)]
    pub quiet: bool,
}

/// Which figures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Which {
    Fig2,
    Fig3,
    Fig4,
    Fig5,
    All,
}

/// The config's choices (`--method`, `--precision`, `--backend`) on the command line, by the
/// names [`crate::config::Choice`] gives them (the same names a `--config` file takes).
macro_rules! choice_value_enum {
    ($($t:ty),*) => {$(
        impl ValueEnum for $t {
            fn value_variants<'a>() -> &'a [Self] {
                <$t as Choice>::ALL
            }
            fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
                Some(clap::builder::PossibleValue::new(self.name()))
            }
        }
    )*};
}
choice_value_enum!(Method, Precision, BackendChoice, TableFormat);

#[derive(Args, Debug)]
pub struct ReproduceArgs {
    /// Which figure.
    #[arg(value_enum)]
    pub which: Which,
    /// Output folder.
    #[arg(long, default_value = "results")]
    pub out: PathBuf,
    /// Where the ensembles run: auto (hardware GPU if any, else CPU), gpu, cpu.
    #[arg(long, value_enum, default_value = "auto")]
    pub backend: BackendChoice,
    /// Float precision of the ensembles.
    #[arg(long, value_enum, default_value = "f32")]
    pub precision: Precision,
    /// Coarse grids (what CI runs); the committed results are the full resolution.
    #[arg(long)]
    pub quick: bool,
    /// No progress notes on stderr.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(Subcommand, Debug)]
pub enum AnalyzeCommand {
    /// Harmonic-balance curves, all branches (Eqs. (2), (14) of the paper; the forced response).
    Hb(CurveArgs),
    /// Exact periodic orbits by shooting and continuation, all branches.
    Periodic(CurveArgs),
    /// Multiple scales (Eqs. (9) of the paper): stationary points, or trajectories with --a-init/--freq-init.
    MultipleScales(MsArgs),
    /// Backbone curve A = √((Ω² − 1)/β̃), or --fit FILE.csv for a1, ω1.
    Backbone(BackboneArgs),
    /// The internal-resonance gap, Eq. (17) of the paper, or ν from a measured gap (--gap-width).
    Gap(GapArgs),
    /// Attractors and basins of a `sweep` CSV: per parameter set, its settled trajectories
    /// clustered by (frequency, amplitude, amplitude2, phase lag), with the share of initial
    /// conditions reaching each.
    Attractors(AttractorArgs),
    /// Basin entropy, boundary basin entropy and the uncertainty exponent of a grid sweep's
    /// basin map (over the two initial conditions that vary), one row per parameter set.
    Boundary(BoundaryArgs),
    /// The saddle between two basins, by edge tracking on many pairs of starts at once (sweep's
    /// flags: one parameter set, a box of starts; under phase control in the loop's whole
    /// state, estimator included), polished into its exact periodic orbit with its Floquet
    /// multipliers (the closed loop's, under phase control).
    #[command(
        mut_arg("backend", |a| a.hide(true)),
        mut_arg("precision", |a| a.hide(true)),
        mut_args(|a| hide_not_taken(a, NOT_TAKEN_BY_BOX))
    )]
    Edge(Box<EdgeArgs>),
    /// The minimal critical shock of each attractor: the smallest kick of (x, v) (and (x2, v2),
    /// coupled) that sends it to another attractor, bisected along many directions at once
    /// (sweep's flags: one parameter set, a box of starts).
    #[command(
        mut_arg("backend", |a| a.hide(true)),
        mut_arg("precision", |a| a.hide(true)),
        mut_args(|a| hide_not_taken(a, NOT_TAKEN_BY_BOX))
    )]
    Shock(Box<ShockArgs>),
    /// Closed-loop decay rates: each trajectory of a sweep (same flags) run to t-end in f64 on
    /// the CPU, kicked, and the return of its fitted A and Ω timed: λ < 0 stable, > 0 unstable.
    #[command(mut_args(|a| hide_not_taken(a, NOT_TAKEN_BY_DECAY)))]
    Decay(Box<DecayArgs>),
}

#[derive(Args, Debug, Default)]
pub struct DecayArgs {
    #[command(flatten)]
    pub sweep: SweepArgs,
    /// Size of the kick to x, relative to the amplitude [default: 1e-6].
    #[arg(long, allow_hyphen_values = true)]
    pub eps: Option<String>,
    /// Time the kicked and the unkicked runs are followed after t-end [default: 3000].
    #[arg(long = "t-decay", allow_hyphen_values = true)]
    pub t_decay: Option<String>,
}

#[derive(Args, Debug, Default, Clone)]
pub struct AttractorArgs {
    /// The CSV written by `duffsweep sweep`.
    pub input: PathBuf,
    /// Relative tolerance: settled rows closer than tol × scale in every coordinate are one
    /// attractor (scale: the parameter set's largest |value|; π for the phase lag) [default: 1e-3].
    #[arg(long, allow_hyphen_values = true)]
    pub tol: Option<String>,
    /// Also write the input rows with an `attractor` column (0 where not settled) to this CSV.
    #[arg(long)]
    pub labels: Option<PathBuf>,
    /// Draw the basins as a map over two input columns (e.g. x0,v0) to STEM.png and STEM.svg.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// The two input columns of the map [default: the two initial-condition columns that vary].
    #[arg(long)]
    pub map: Option<String>,
    /// With --plot: draw a bifurcation diagram instead — every attractor's Ω, A (and A2) against
    /// this parameter column (the one the file's parameter sets differ in).
    #[arg(long)]
    pub diagram: Option<String>,
    /// CSV output file (default: stdout).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// No summary on stderr.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(Args, Debug, Default)]
pub struct ShockArgs {
    #[command(flatten)]
    pub sweep: SweepArgs,
    /// Directions of the kick: in the (x/A*, v/(ΩA*)) plane, or, coupled, on the unit sphere of
    /// (x/A*, v/(ΩA*), x2/A2*, v2/(ΩA2*)) [default: 64].
    #[arg(long)]
    pub directions: Option<String>,
    /// Bisection tolerance of the kick's size (in the scaled units) [default: 1e-4].
    #[arg(long, allow_hyphen_values = true)]
    pub eps: Option<String>,
    /// Instead of bisecting, run every size 0, h, 2h, … along each direction up to the first
    /// that leaves (a brute-force search; slower).
    #[arg(long = "grid-step", allow_hyphen_values = true)]
    pub grid_step: Option<String>,
    /// Rounds of refinement around the best direction found (16 directions each, in a shrinking
    /// cone), so the shock is not bounded by the sampled directions alone [default: 0].
    #[arg(long, allow_hyphen_values = true)]
    pub refine: Option<String>,
}

#[derive(Args, Debug, Default)]
pub struct EdgeArgs {
    #[command(flatten)]
    pub sweep: SweepArgs,
    /// Pairs of starts tracked at once [default: 8].
    #[arg(long)]
    pub pairs: Option<String>,
    /// A pair is bisected until its ends are this close (relative to the attractors' A and ΩA,
    /// and A2 and ΩA2 coupled) [default: 1e-9].
    #[arg(long, allow_hyphen_values = true)]
    pub eps: Option<String>,
    /// The edge state has settled when it moves less than this in one period (scaled as --eps;
    /// under phase control, the relative change of its estimator's Ω̂ and fitted A)
    /// [default: 1e-8].
    #[arg(long = "edge-tol", allow_hyphen_values = true)]
    pub edge_tol: Option<String>,
    /// Most periods followed (drive periods, or under phase control periods of the attractor of
    /// larger A) [default: 200].
    #[arg(long)]
    pub periods: Option<String>,
}

#[derive(Args, Debug, Default, Clone)]
pub struct BoundaryArgs {
    /// The CSV (or Parquet) written by `duffsweep sweep` over a grid of two initial conditions,
    /// or the labels file written by `basins refine`.
    pub input: PathBuf,
    /// Side of the boxes, in grid cells, that basin entropy counts labels in.
    #[arg(long = "box", default_value = "5")]
    pub box_size: String,
    /// Relative tolerance of the clustering into attractors, as for `analyze attractors`
    /// [default: 1e-3].
    #[arg(long, allow_hyphen_values = true)]
    pub tol: Option<String>,
    /// CSV output file (default: stdout).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// No per-set note on stderr.
    #[arg(long)]
    pub quiet: bool,
}

/// Model parameters shared by `sweep` (where each takes a RANGE) and `analyze` (single values).
#[derive(Args, Debug, Default, Clone)]
pub struct ParamArgs {
    /// Force amplitude f0 [default: 1].
    #[arg(long, allow_hyphen_values = true)]
    pub f0: Option<String>,
    /// Damping Q⁻¹ (Q1⁻¹ for coupled) [default: 0.1; coupled 0.03].
    #[arg(long = "q-inv", allow_hyphen_values = true)]
    pub q_inv: Option<String>,
    /// Cubic coefficient β [default: β̃ = 0.1, i.e. β = 0.1333…; coupled β = 0.005].
    #[arg(long, allow_hyphen_values = true)]
    pub beta: Option<String>,
    /// β̃ = 3β/4 instead of --beta.
    #[arg(long = "beta-tilde", allow_hyphen_values = true)]
    pub beta_tilde: Option<String>,
    /// Linear stiffness α of x (x1): ẍ + Q⁻¹ẋ + αx + βx³ = … [default: 1]; −1 with β > 0 is
    /// the double-well oscillator.
    #[arg(long, allow_hyphen_values = true)]
    pub alpha: Option<String>,
}

/// The linear mode of the coupled model, Eq. (13) (a RANGE each in `sweep`).
#[derive(Args, Debug, Default, Clone)]
pub struct ModeArgs {
    /// ω2 of the linear mode (coupled) [default: 1.3].
    #[arg(long, allow_hyphen_values = true)]
    pub omega2: Option<String>,
    /// Q2⁻¹ of the linear mode (coupled) [default: 0.0039, i.e. ω2⁻¹Q2⁻¹ = 0.003].
    #[arg(long = "q2-inv", allow_hyphen_values = true)]
    pub q2_inv: Option<String>,
    /// Coupling J1 of x2 into the Duffing mode (coupled) [default: 1e-4].
    #[arg(long, allow_hyphen_values = true)]
    pub j1: Option<String>,
    /// Coupling J2 of x1 into the linear mode (coupled) [default: 1].
    #[arg(long, allow_hyphen_values = true)]
    pub j2: Option<String>,
}

#[derive(Args, Debug, Default, Clone)]
pub struct CurveArgs {
    /// Model: forced (curves against --omega), self-sustained (default), coupled (against --phi0).
    #[arg(long, value_enum)]
    pub model: Option<ModelArg>,
    /// Phase shifts φ0 (RANGE, each in (0, π)) [default: 0.01pi:0.99pi:99].
    #[arg(long, allow_hyphen_values = true)]
    pub phi0: Option<String>,
    /// Drive frequencies Ω of the forced model (RANGE, > 0) [default: 0.5:3.5:31].
    #[arg(long, allow_hyphen_values = true)]
    pub omega: Option<String>,
    #[command(flatten)]
    pub params: ParamArgs,
    #[command(flatten)]
    pub mode: ModeArgs,
    /// Largest continuation step (arclength in scaled variables) [default: hb 0.01, periodic 0.05].
    #[arg(long = "max-step", allow_hyphen_values = true)]
    pub max_step: Option<String>,
    /// Integration steps per period of the periodic orbits [default: 4096].
    #[arg(long = "steps-per-period", allow_hyphen_values = true)]
    pub steps_per_period: Option<String>,
    /// periodic, forced: seek orbits that close after M drive periods (period-doubled and
    /// subharmonic orbits; seed them with --seeds from a sweep with --sections) [default: 1].
    #[arg(long = "period-multiple", value_name = "M")]
    pub period_multiple: Option<String>,
    /// periodic, and hb under phase control: the time step of the sweep whose closed loop's
    /// Floquet multipliers fill the stable, loop_multiplier_max and loop_decay_rate columns
    /// [default: the model's, 0.01].
    #[arg(long, allow_hyphen_values = true)]
    pub dt: Option<String>,
    /// hb under phase control: what fills the stable column. loop (default): the closed loop's
    /// multipliers of the exact orbit each point converges to (seconds to a minute or two);
    /// folds: the fold heuristic alone (instant; small-φ0 end stable, changing at each fold).
    #[arg(long)]
    pub stability: Option<String>,
    /// periodic: more starts for the shooting, from a CSV of settled states (`analyze
    /// attractors` output, or a `sweep` CSV): forced, its rows' omega_drive, x0, v0 (integrated
    /// onto the orbit first); phase control, phi0, frequency, amplitude. Finds orbits harmonic
    /// balance has no root near.
    #[arg(long)]
    pub seeds: Option<PathBuf>,
    /// CSV output file (default: stdout).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// No summary on stderr.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(Args, Debug, Default, Clone)]
pub struct MsArgs {
    /// Phase shifts φ0 (RANGE, each in (0, π)) [default: 0.01pi:0.99pi:99; trajectories 5pi/6].
    #[arg(long, allow_hyphen_values = true)]
    pub phi0: Option<String>,
    #[command(flatten)]
    pub params: ParamArgs,
    /// Initial amplitudes A(τi) of trajectories (RANGE, > 0); with --freq-init.
    #[arg(long = "a-init", allow_hyphen_values = true)]
    pub a_init: Option<String>,
    /// Initial frequencies Ω(τi) = 1 + ω(τi) of trajectories (RANGE); with --a-init.
    #[arg(long = "freq-init", allow_hyphen_values = true)]
    pub freq_init: Option<String>,
    /// Initial slow time τi (> 0) [default: 1].
    #[arg(long = "tau-i", allow_hyphen_values = true)]
    pub tau_i: Option<String>,
    /// Final slow time [default: 200].
    #[arg(long = "tau-end", allow_hyphen_values = true)]
    pub tau_end: Option<String>,
    /// Points per trajectory, geometrically spaced in τ [default: 400].
    #[arg(long, allow_hyphen_values = true)]
    pub points: Option<String>,
    /// CSV output file (default: stdout).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

#[derive(Args, Debug, Default, Clone)]
pub struct BackboneArgs {
    /// Frequencies Ω of the curve (RANGE, ≥ 1) [default: 1:3:201].
    #[arg(long, allow_hyphen_values = true)]
    pub omega: Option<String>,
    #[command(flatten)]
    pub params: ParamArgs,
    /// Fit A1 = a1 √((Ω/ω1)² − 1) to the (Ω, A) columns of this CSV instead.
    #[arg(long)]
    pub fit: Option<PathBuf>,
    /// Frequency column of --fit [default: frequency].
    #[arg(long = "freq-col")]
    pub freq_col: Option<String>,
    /// Amplitude column of --fit [default: amplitude].
    #[arg(long = "amp-col")]
    pub amp_col: Option<String>,
    /// CSV output file (default: stdout).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

#[derive(Args, Debug, Default, Clone)]
pub struct GapArgs {
    /// Frequency ω2 of the higher mode.
    #[arg(long, allow_hyphen_values = true)]
    pub omega2: Option<String>,
    /// Q2⁻¹ of the higher mode (curve) [default: 0, the large-Q2 limit].
    #[arg(long = "q2-inv", allow_hyphen_values = true)]
    pub q2_inv: Option<String>,
    /// sin Φ0, the phase shift at the gap without internal resonance.
    #[arg(long = "sin-phi0-uncoupled", allow_hyphen_values = true)]
    pub sin_phi0_uncoupled: Option<String>,
    /// ν (curve).
    #[arg(long, allow_hyphen_values = true)]
    pub nu: Option<String>,
    /// Frequencies of the curve (RANGE, > 0; Ω = ω2 with Q2⁻¹ = 0, where sin φ0 is infinite, is
    /// left out) [default: 0.95·ω2 : 1.05·ω2 : 2000].
    #[arg(long, allow_hyphen_values = true)]
    pub omega: Option<String>,
    /// Write the gap interval(s) (gap_lo, gap_hi) instead of the curve.
    #[arg(long)]
    pub intervals: bool,
    /// Measured gap width ΔΩ: estimate ν (large-Q2 limit) instead of the curve.
    #[arg(long = "gap-width", allow_hyphen_values = true)]
    pub gap_width: Option<String>,
    /// Uncertainty of ω2 for the estimate [default: 0].
    #[arg(long = "omega2-err", allow_hyphen_values = true)]
    pub omega2_err: Option<String>,
    /// Uncertainty of ΔΩ for the estimate [default: 0].
    #[arg(long = "gap-width-err", allow_hyphen_values = true)]
    pub gap_width_err: Option<String>,
    /// Uncertainty of sin Φ0 for the estimate [default: 0].
    #[arg(long = "sin-phi0-err", allow_hyphen_values = true)]
    pub sin_phi0_err: Option<String>,
    /// CSV output file (default: stdout).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ModelArg {
    Forced,
    SelfSustained,
    Coupled,
}

impl From<ModelArg> for Model {
    fn from(m: ModelArg) -> Model {
        match m {
            ModelArg::Forced => Model::Forced,
            ModelArg::SelfSustained => Model::SelfSustained,
            ModelArg::Coupled => Model::Coupled,
        }
    }
}

/// Every numeric flag takes a RANGE: a value, a comma list, or start:stop:count; a `pi` suffix
/// multiplies by π.
#[derive(Args, Debug, Default)]
pub struct SweepCommand {
    #[command(flatten)]
    pub sweep: SweepArgs,
    /// Check the flags and the output paths, say on stderr what the run would do (rows, steps,
    /// shard, files) and exit, integrating and writing nothing (e.g. before a job array).
    #[arg(long = "dry-run")]
    pub dry_run: bool,
}

/// The flags of a sweep, which `sweep`, `diagram`, `basins` and `attractors` share.
#[derive(Args, Debug, Default)]
pub struct SweepArgs {
    /// Model: forced (drive f0 cos Ωt), self-sustained (f0 cos(φ+φ0), default), coupled.
    #[arg(long, value_enum)]
    pub model: Option<ModelArg>,
    /// Phase shift φ0 (RANGE) [default: 0.01pi:0.99pi:99].
    #[arg(long, allow_hyphen_values = true)]
    pub phi0: Option<String>,
    /// Drive frequency Ω of the forced model (RANGE) [default: 0.5:3.5:31].
    #[arg(long, allow_hyphen_values = true)]
    pub omega: Option<String>,
    #[command(flatten)]
    pub params: ParamArgs,
    #[command(flatten)]
    pub mode: ModeArgs,
    /// Initial x (x1) (RANGE) [default: 1].
    #[arg(long, allow_hyphen_values = true)]
    pub x0: Option<String>,
    /// Initial ẋ (RANGE) [default: 0].
    #[arg(long, allow_hyphen_values = true)]
    pub v0: Option<String>,
    /// Initial x2 (coupled) (RANGE) [default: 0].
    #[arg(long = "x2-0", allow_hyphen_values = true)]
    pub x2_0: Option<String>,
    /// Initial ẋ2 (coupled) (RANGE) [default: 0].
    #[arg(long = "v2-0", allow_hyphen_values = true)]
    pub v2_0: Option<String>,
    /// Time step [default: 0.01].
    #[arg(long, allow_hyphen_values = true)]
    pub dt: Option<String>,
    /// Integration time [default: forced 1000, self-sustained 10000, coupled 6000].
    #[arg(long = "t-end", allow_hyphen_values = true)]
    pub t_end: Option<String>,
    /// Final interval over which observables are measured [default: 200; coupled 400].
    #[arg(long = "t-measure", allow_hyphen_values = true)]
    pub t_measure: Option<String>,
    /// Relative spread of Ω and A at most this counts as settled (status ok) [default: 1e-4].
    #[arg(long = "settle-tol", allow_hyphen_values = true)]
    pub settle_tol: Option<String>,
    /// Integration scheme.
    #[arg(long, value_enum)]
    pub method: Option<Method>,
    /// Float precision of the integration.
    #[arg(long, value_enum)]
    pub precision: Option<Precision>,
    /// Where to run: auto (hardware GPU if any, else CPU), gpu, cpu.
    #[arg(long, value_enum)]
    pub backend: Option<BackendChoice>,
    /// Output file (default: stdout, CSV): CSV, or Parquet where it ends in .parquet or .pq.
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Metadata sidecar path (default: OUTPUT.json next to the output; none for stdout unless
    /// given).
    #[arg(long)]
    pub meta: Option<PathBuf>,
    /// No progress bar and no backend note on stderr.
    #[arg(long)]
    pub quiet: bool,
    /// Ramp one parameter (phi0, omega, alpha, f0, q-inv, beta, omega2, q2-inv, j1, j2): its values are
    /// visited in order, each run starting from the final state of the previous one (the
    /// others' product runs in parallel as usual); hysteresis up and down a branch.
    #[arg(long)]
    pub ramp: Option<String>,
    /// With --ramp: visit the ramped values from the last to the first.
    #[arg(long = "ramp-down")]
    pub ramp_down: bool,
    /// A TOML file of flags (keys: the long flag names, e.g. `model = "coupled"`, `phi0 =
    /// "0.2pi:0.8pi:61"`, `x0 = [0, 5]`, `quiet = true`); flags given here override it. A
    /// subcommand other than sweep refuses the keys it does not take, as it refuses the flags.
    #[arg(long)]
    pub config: Option<std::path::PathBuf>,
    /// A CSV of explicit rows of some inputs (its columns named as the sweep's: phi0 … v2_0;
    /// other columns ignored), e.g. `analyze periodic` orbits or `analyze attractors` starts: the
    /// sweep is its rows times the product of the other inputs' ranges.
    #[arg(long)]
    pub points: Option<std::path::PathBuf>,
    /// Run only block I (from 0) of N contiguous blocks of the rows (a `row` column gives each
    /// row's number in the whole sweep); `duffsweep merge` joins the N files.
    #[arg(
        long,
        value_name = "I/N",
        conflicts_with = "shard_from_env",
        allow_hyphen_values = true
    )]
    pub shard: Option<String>,
    /// Take the shard from the environment: Slurm job arrays (SLURM_ARRAY_TASK_ID minus
    /// SLURM_ARRAY_TASK_MIN, of SLURM_ARRAY_TASK_COUNT), or HQ_TASK_ID / JOB_COMPLETION_INDEX
    /// (HyperQueue, Kubernetes Indexed Jobs) with --shard-count.
    #[arg(long)]
    pub shard_from_env: bool,
    /// Record the last K crossings (K ≤ 1024) of the Poincaré section per trajectory: forced, the
    /// stroboscopic times t = (n + ψ/2π)·2π/Ω; phase control, the force's phase φ + φ0 through
    /// ψ. Written to --sections-out; the CSV's `period` column is filled from them.
    #[arg(long, value_name = "K")]
    pub sections: Option<String>,
    /// The section's phase ψ (radians, e.g. 0.5pi) [default: 0].
    #[arg(long = "section-phase", allow_hyphen_values = true, value_name = "PSI")]
    pub section_phase: Option<String>,
    /// Crossings are recorded from this time on [default: forced t-end − (K+1) drive periods of
    /// the slowest Ω; phase control t-end/2].
    #[arg(long = "t-transient", value_name = "T")]
    pub t_transient: Option<String>,
    /// The largest Lyapunov exponent of each trajectory (column `lyapunov`, per unit time): a
    /// tangent integrated beside the state by the same scheme, renormalised every 32 steps, its
    /// growth accumulated after --t-transient. Under phase control the force is taken as given.
    #[arg(long)]
    pub lyapunov: bool,
    /// The sections CSV (row, k, t, x, v, x2, v2) [default: OUTPUT with .sections.csv].
    #[arg(long = "sections-out", value_name = "FILE")]
    pub sections_out: Option<PathBuf>,
    /// The number of shards, with --shard-from-env outside Slurm.
    #[arg(long, requires = "shard_from_env")]
    pub shard_count: Option<usize>,
    /// Draw N starts from the box the initial-condition ranges span (e.g. --x0 -8,8 --v0
    /// -16,16): uniform (independent) or sobol (low-discrepancy, digitally shifted by the seed).
    #[arg(long, value_name = "uniform:N|sobol:N")]
    pub sample: Option<String>,
    /// The seed of --sample (a whole number) [default: 0].
    #[arg(long)]
    pub seed: Option<String>,
    /// The rows' file format [default: by -o's extension: .parquet is Parquet, else CSV]. The
    /// sections file takes the same format unless --sections-out names another.
    #[arg(long, value_enum)]
    pub format: Option<TableFormat>,
    /// Save the run's progress to FILE (and FILE.rows) every --checkpoint-every seconds and at
    /// SIGINT/SIGTERM, so that --resume FILE continues it after a crash; removed on success.
    #[arg(long, value_name = "FILE")]
    pub checkpoint: Option<PathBuf>,
    /// Seconds between checkpoints [default: 60].
    #[arg(long, value_name = "SECONDS")]
    pub checkpoint_every: Option<String>,
    /// Continue the run saved in FILE (the same command, with --resume FILE; it goes on
    /// checkpointing there).
    #[arg(long, value_name = "FILE")]
    pub resume: Option<PathBuf>,
}

/// `--shard-from-env`: "I/N" from the job scheduler's variables, or a text naming what is
/// missing, which holds `config::SHARD_UNKNOWN` (the config's check then says it).
fn shard_from_env(count: Option<usize>) -> String {
    let var = |k: &str| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.trim().parse::<usize>().ok())
    };
    if let (Some(id), Some(n)) = (var("SLURM_ARRAY_TASK_ID"), var("SLURM_ARRAY_TASK_COUNT")) {
        let min = var("SLURM_ARRAY_TASK_MIN").unwrap_or(0);
        return format!(
            "{}/{n} (SLURM_ARRAY_TASK_ID {id} − SLURM_ARRAY_TASK_MIN {min} of SLURM_ARRAY_TASK_COUNT {n})",
            id.saturating_sub(min)
        );
    }
    let id = var("HQ_TASK_ID").or_else(|| var("JOB_COMPLETION_INDEX"));
    match (id, count) {
        (Some(i), Some(n)) => format!("{i}/{n} (HQ_TASK_ID or JOB_COMPLETION_INDEX of --shard-count)"),
        (Some(i), None) => format!("{i}/{SHARD_UNKNOWN} (HQ_TASK_ID or JOB_COMPLETION_INDEX is {i}, and N is not known: give --shard-count N)"),
        (None, _) => format!("{SHARD_UNKNOWN} (none of SLURM_ARRAY_TASK_ID with SLURM_ARRAY_TASK_COUNT, HQ_TASK_ID or JOB_COMPLETION_INDEX is set: run it as a task of a job array, or give --shard I/N)"),
    }
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Trajectories per measurement.
    #[arg(long, default_value_t = 65536)]
    pub trajectories: usize,
    /// Trajectories of the short-trajectory case (2,000 steps each, timed with and without
    /// writing CSV and Parquet; 0 leaves it out).
    #[arg(long, default_value_t = 1_000_000)]
    pub short_trajectories: usize,
    /// Steps per trajectory.
    #[arg(long, default_value_t = 20000)]
    pub steps: u32,
    /// Backends to measure (comma list of cpu, gpu).
    #[arg(long, default_value = "cpu,gpu")]
    pub backends: String,
    /// Markdown report to write (atomically).
    #[arg(long, default_value = "results/bench.md")]
    pub report: PathBuf,
    /// Pairs of runs (baseline, variant, in turn) for each overhead the report compares
    /// (sections, --lyapunov, the uniform self-sustained ensemble); 0 leaves them out.
    #[arg(long, default_value_t = 3)]
    pub pairs: usize,
}

impl SweepArgs {
    /// The raw inputs for `SweepConfig::from_inputs`.
    pub fn inputs(&self) -> SweepInputs {
        let r = |s: &Option<String>| s.clone().map(Given::Text);
        SweepInputs {
            model: self.model.map(Model::from),
            ranges: vec![
                (Input::Phi0, r(&self.phi0)),
                (Input::F0, r(&self.params.f0)),
                (Input::OmegaDrive, r(&self.omega)),
                (Input::Alpha, r(&self.params.alpha)),
                (Input::QInv, r(&self.params.q_inv)),
                (Input::Beta, r(&self.params.beta)),
                (Input::Omega2, r(&self.mode.omega2)),
                (Input::Q2Inv, r(&self.mode.q2_inv)),
                (Input::J1, r(&self.mode.j1)),
                (Input::J2, r(&self.mode.j2)),
                (Input::X0, r(&self.x0)),
                (Input::V0, r(&self.v0)),
                (Input::X2_0, r(&self.x2_0)),
                (Input::V2_0, r(&self.v2_0)),
            ],
            beta_tilde: r(&self.params.beta_tilde),
            dt: r(&self.dt),
            t_end: r(&self.t_end),
            t_measure: r(&self.t_measure),
            settle_tol: r(&self.settle_tol),
            method: self.method,
            precision: self.precision,
            backend: self.backend,
            output: self.output.clone(),
            meta: self.meta.clone(),
            quiet: self.quiet,
            ramp: self.ramp.clone(),
            ramp_down: self.ramp_down,
            config_file: self.config.clone(),
            points: self.points.clone(),
            sections: r(&self.sections),
            section_phase: r(&self.section_phase),
            t_transient: r(&self.t_transient),
            sections_out: self.sections_out.clone(),
            lyapunov: self.lyapunov,
            sample: self.sample.clone(),
            seed: self.seed.clone(),
            format: self.format,
            checkpoint: self.checkpoint.clone(),
            checkpoint_every: self.checkpoint_every.clone(),
            resume: self.resume.clone(),
            shard: if self.shard_from_env {
                Some(shard_from_env(self.shard_count))
            } else {
                self.shard.clone()
            },
        }
    }
}
