//! Command line (the only module that knows clap): `check`, `run`, `bench`.

use anyhow::{Context, Result};
use std::io::Write;

/// Print to stdout, ignoring a closed pipe (`capsule-view check … | head` must not panic).
macro_rules! out {
    ($($t:tt)*) => {{
        let _ = writeln!(std::io::stdout().lock(), $($t)*);
    }};
}
use capsule_view::bench;
use capsule_view::case::{Case, Initial};
use capsule_view::checkpoint::{self, Checkpoint};
use capsule_view::error::Error;
use capsule_view::fluid::FluidState;
use capsule_view::log::meta as log_meta;
use capsule_view::log::McapSink;
use capsule_view::record::rerun_sink::{self, Display, RerunSink, Target};
use capsule_view::record::CheckpointTarget;
use capsule_view::record::Recorders;
use capsule_view::sim::{base, Profile, Progress, Simulation, StopReason};
use capsule_view::sweep::{self, Overrides};
use clap::{Args, Parser, Subcommand};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

#[derive(Parser)]
#[command(
    name = "capsule-view",
    version,
    about = "Capsules in microfluidic channels: Navier–Stokes solver recording to Rerun and MCAP"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Validate a case file and print the resolved parameters.
    Check {
        case: PathBuf,
        #[command(flatten)]
        over: OverrideArgs,
    },
    /// Run a case; writes a Rerun recording (or streams to a viewer) and an MCAP log.
    Run {
        case: PathBuf,
        #[command(flatten)]
        viewer: ViewerArgs,
        /// MCAP log path (default: beside the .rrd, or recordings/<case>.mcap when live).
        #[arg(long)]
        mcap: Option<PathBuf>,
        #[command(flatten)]
        over: OverrideArgs,
        /// Override stop.t_end.
        #[arg(long)]
        t_end: Option<f64>,
        /// Plain progress lines even on a terminal.
        #[arg(long)]
        plain: bool,
        /// Write no recording and no log (timing runs: nothing is assembled for outputs).
        #[arg(long, conflicts_with_all = ["save", "spawn", "connect", "mcap"])]
        no_record: bool,
        #[command(flatten)]
        reliability: RunReliability,
    },
    /// Turn an MCAP log into a Rerun recording for offline inspection: every scalar series
    /// (grouped per capsule and pair, passage metrics marked), centroid tracks, the membranes'
    /// mid-plane sections and the walls, with the default layout.
    /// (Default output: beside the log, `<name>.replay.rrd`.)
    Replay {
        mcap: PathBuf,
        #[command(flatten)]
        viewer: ViewerArgs,
        /// Overwrite an existing output .rrd.
        #[arg(long)]
        force: bool,
    },
    /// Benchmark a full fluid step on the corner (not a test).
    Bench {
        /// Cells across the duct (3·2^k or 9·2^k: the multigrid halves, and divides 9 by 3, down to 3 across).
        #[arg(long, value_delimiter = ',', default_value = "24,48")]
        cells_across: Vec<usize>,
        #[arg(long, default_value_t = 50.0)]
        re: f64,
        #[arg(long, default_value_t = 10)]
        steps: usize,
        #[arg(long, default_value_t = 3)]
        repeats: usize,
        /// Which solves run conjugate gradients preconditioned by one V-cycle: off, pressure,
        /// all (default: the case default, `solver.krylov`).
        #[arg(long)]
        krylov: Option<String>,
    },
    /// Benchmark membrane force evaluations (not a test).
    BenchMembrane(MembraneBench),
    /// Stability stress matrix (not a test): Ca × Re × Δt multiplier × membrane level on a
    /// short corner, plus an off-axis capsule and a train at d0 = 0.05; each point must finish
    /// or stop with a diagnosis and leave readable outputs. Writes OUT/stress.{md,csv}.
    BenchStress {
        #[arg(long, default_value = "recordings/stress")]
        out: PathBuf,
        /// The reduced matrix of the CI test (4 points).
        #[arg(long)]
        reduced: bool,
        /// Only the points whose name contains this.
        #[arg(long)]
        only: Option<String>,
        /// Override every point's stop.t_end.
        #[arg(long)]
        t_end: Option<f64>,
        /// Concurrent runs.
        #[arg(long, default_value_t = 2)]
        jobs: usize,
    },
    /// Run time against error (not a test): CASE at several resolutions, membrane levels and
    /// Δt multipliers; wall time, peak memory, passage metrics and their errors against the
    /// finest point. Writes OUT/accuracy.{md,csv} and OUT/accuracy_pareto.{png,svg}.
    BenchAccuracy {
        case: PathBuf,
        #[arg(long)]
        out: PathBuf,
        #[arg(long, value_delimiter = ',', default_value = "8,16")]
        cells_per_diameter: Vec<i64>,
        #[arg(long, value_delimiter = ',', default_value = "3")]
        levels: Vec<i64>,
        /// Δt multipliers (scale cfl, spectral_cfl, membrane_cfl and dt_max).
        #[arg(long, value_delimiter = ',', default_value = "1")]
        dt: Vec<f64>,
        /// Runs per point (the wall time is their median).
        #[arg(long, default_value_t = 1)]
        repeats: usize,
        /// Explicit points CPD:LEVEL:DT instead of every combination of the three lists,
        /// e.g. 8:3:1,16:3:1,16:4:1.
        #[arg(long, value_delimiter = ',')]
        points: Vec<String>,
    },
    /// Passage metrics of every capsule of one or many runs: summary.json, summary.csv and the
    /// plots (PNG + SVG) in DIR (pairs and trains normalised by a single capsule's Veq at the
    /// same Re, Ca and resolution when that run is among the inputs; else by their own).
    Report {
        #[arg(required = true)]
        mcaps: Vec<PathBuf>,
        #[arg(long)]
        out: PathBuf,
    },
    /// Run many cases, at most --jobs at a time, skipping those whose outputs are complete
    /// (OUT/<name>.done and a whole MCAP); or write a Slurm job array (--emit-slurm DIR).
    Sweep {
        #[arg(required = true)]
        cases: Vec<PathBuf>,
        /// Concurrent runs (each gets cores/jobs rayon threads).
        #[arg(long, default_value_t = 1)]
        jobs: usize,
        /// Output folder of the runs (.rrd, .mcap, .log, .ckpt, .done per case, and
        /// sweep-summary.md).
        #[arg(long, default_value = "recordings/sweep")]
        out: PathBuf,
        /// Simulated time between two checkpoints of each run (a/U0); an interrupted case
        /// resumes from its latest one.
        #[arg(long, default_value_t = 5.0)]
        checkpoint_every: f64,
        /// Folder of the committed results: each case that ends (complete or stopped) leaves
        /// there its compact log (capsule and pair series, outlines: what `report` reads) and
        /// its `.done` marker, so that `report --out DIR DIR/*.mcap` rebuilds every figure.
        #[arg(long)]
        results: Option<PathBuf>,
        #[command(flatten)]
        over: OverrideArgs,
        /// Write DIR/sweep.slurm + DIR/cases.txt for a cluster instead of running here.
        #[arg(long)]
        emit_slurm: Option<PathBuf>,
        /// Slurm: CPUs per task.
        #[arg(long, default_value_t = 8)]
        slurm_cpus: usize,
        /// Slurm: time limit per task.
        #[arg(long, default_value = "48:00:00")]
        slurm_time: String,
    },
    /// Steady state of each capsule of straight-duct runs (slopes of A and V over the final
    /// window; `analysis::steady`): Veq, Aeq and the settling time, or the growth rate of A.
    Steady {
        #[arg(required = true)]
        mcaps: Vec<PathBuf>,
        /// Final window, a/U0.
        #[arg(long, default_value_t = 4.0)]
        window: f64,
        /// Largest |dA/dt| of a steady capsule, per a/U0, relative to its deformation
        /// max(A − A(0), 0.01).
        #[arg(long, default_value_t = 0.01)]
        tol_a: f64,
        /// Largest |dV/dt|/V of a steady capsule, per a/U0.
        #[arg(long, default_value_t = 1e-3)]
        tol_v: f64,
        /// Also write the table as CSV to this file.
        #[arg(long)]
        csv: Option<PathBuf>,
    },
    /// Linear stability of a saved membrane (`capsule::modes`): the extreme eigenvalues of the
    /// symmetric part of its stiffness K = −∂F/∂X, alone and with the RPY mobility of the
    /// kernel's blobs: negative stiffness (spatial instability) and the explicit AB2 step limit.
    Modes {
        /// The case the checkpoint belongs to (its membrane operators are the ones analysed; use
        /// --operator/--stencil/--force-area to analyse another operator on the same state).
        case: PathBuf,
        /// Checkpoint of a run of that case.
        checkpoint: PathBuf,
        /// Capsule index within the checkpoint.
        #[arg(long, default_value_t = 0)]
        capsule: usize,
        /// Force parts to analyse.
        #[arg(long, value_delimiter = ',', default_value = "elastic,bending,total", value_parser = ["elastic", "bending", "total"])]
        parts: Vec<String>,
        /// Bending operator to analyse instead of the case's.
        #[arg(long, value_parser = ["fitted", "energy"])]
        operator: Option<String>,
        /// Curvature stencil of the fitted operator instead of the case's.
        #[arg(long, value_parser = ["one-ring", "two-ring"])]
        stencil: Option<String>,
        /// Lowest modes to print.
        #[arg(long, default_value_t = 4)]
        count: usize,
        /// Lanczos iterations.
        #[arg(long, default_value_t = 300)]
        steps: usize,
        /// Skip the mobility (RPY) analysis (its dense 3N × 3N matrix: 0.5 GB at 2562 nodes).
        #[arg(long)]
        no_mobility: bool,
        /// Also write the triangles (centroid offset, stretches, tensions, smallest angle) and
        /// the nodes (position, reference position) as CSV files PREFIX.triangles.csv and
        /// PREFIX.nodes.csv.
        #[arg(long)]
        dump: Option<PathBuf>,
        #[command(flatten)]
        over: OverrideArgs,
    },
    /// Print scalar series of an MCAP log as a table (no names: list the series).
    Series {
        mcap: PathBuf,
        /// Series names, e.g. capsule/0/speed solver/dt.
        names: Vec<String>,
        /// Print every n-th sample.
        #[arg(long, default_value_t = 1)]
        every: usize,
    },
}

/// Where the Rerun data go (`run`, `replay`).
#[derive(Args)]
struct ViewerArgs {
    /// Save the Rerun recording to this .rrd file (run: default recordings/<case>.rrd).
    #[arg(long, conflicts_with_all = ["spawn", "connect"])]
    save: Option<PathBuf>,
    /// Spawn a Rerun viewer (the `rerun` executable on PATH) and stream to it.
    #[arg(long, conflicts_with = "connect")]
    spawn: bool,
    /// Stream to a running viewer, e.g. 127.0.0.1:9876 or rerun+http://host:port/proxy.
    #[arg(long)]
    connect: Option<String>,
    /// Open the layout on this tab instead of its group's first (repeatable, one per tab group),
    /// e.g. "Membrane health", "Fluid and solver", "Case"; a name the layout lacks is an error
    /// that lists the tabs.
    #[arg(long, value_name = "NAME")]
    open_tab: Vec<String>,
}

impl ViewerArgs {
    /// The target these flags name, saving to `default` when none is given.
    fn target(&self, default: PathBuf) -> Target {
        match (&self.save, self.spawn, &self.connect) {
            (_, true, _) => Target::Spawn,
            (_, false, Some(a)) => Target::Connect(a.clone()),
            (Some(p), false, None) => Target::Save(p.clone()),
            (None, false, None) => Target::Save(default),
        }
    }
}

/// Checkpoints, resume and the safety of a run's outputs (docs/reliability.md).
#[derive(Args)]
struct RunReliability {
    /// Write a checkpoint every T of simulated time (a/U0), and at the end of the run.
    #[arg(long, value_name = "T")]
    checkpoint_every: Option<f64>,
    /// Checkpoint file (default: beside the recording, <name>.ckpt). Ctrl-C always writes one;
    /// named without --checkpoint-every, it is written once, at the end of the run.
    #[arg(long, value_name = "PATH")]
    checkpoint: Option<PathBuf>,
    /// Continue the run saved in this checkpoint (of the same case; stop.t_end may be larger).
    /// Writes new outputs (default <checkpoint name>.resume-<step>.{rrd,mcap}); the new MCAP
    /// starts with the old log's messages up to the checkpoint, so it covers the whole run.
    #[arg(long, value_name = "CKPT")]
    resume: Option<PathBuf>,
    /// Overwrite existing output files (.rrd, .mcap, checkpoint) instead of refusing.
    #[arg(long)]
    force: bool,
    /// Flush the MCAP log and the Rerun file at least every this many seconds of wall time
    /// (what a hard kill can lose).
    #[arg(long, value_name = "SECONDS", default_value_t = 10.0)]
    flush_every: f64,
}

/// A run stopped by Ctrl-C (exit code 130), its checkpoint written.
#[derive(Debug)]
struct Interrupted(String);

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Interrupted {}

#[derive(Args)]
struct MembraneBench {
    /// Icosphere levels (4 = 2562 nodes, 5 = 10242).
    #[arg(long, value_delimiter = ',', default_value = "4,5")]
    levels: Vec<usize>,
    #[arg(long, default_value_t = 200)]
    evals: usize,
    #[arg(long, default_value_t = 5)]
    repeats: usize,
}

/// Ctrl-C (or SIGTERM) sets `flag` and prints `what` ("interrupt: …"); a second one quits at
/// once with 130.
fn on_ctrl_c(flag: &Arc<AtomicBool>, what: &'static str) -> std::result::Result<(), ctrlc::Error> {
    let flag = flag.clone();
    ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::SeqCst) {
            std::process::exit(130);
        }
        eprintln!("\ninterrupt: {what}");
    })
}

/// The command-line overrides of a case (`check`, `run`, `sweep`, `modes`): clap's side of
/// [`Overrides`].
#[derive(Clone, Debug, Default, Args)]
struct OverrideArgs {
    /// Override numerics.cells_per_diameter (4, 8, 12, 16, 24, 32, 48, 64, 96, 128).
    #[arg(long)]
    cells_per_diameter: Option<u32>,
    /// Override capsule.mesh_level (2..=5: 162, 642, 2562, 10242 nodes).
    #[arg(long)]
    mesh_level: Option<usize>,
    /// Override capsule.force_area: "reference" (consistent forces) or "current" (the study's
    /// code: forces weighted by the current triangle area).
    #[arg(long, value_parser = ["reference", "current"])]
    force_area: Option<String>,
    /// Switch geometry.mirror_z on: solve the half z > 0 with a mirror plane at z = 0.
    #[arg(long)]
    mirror_z: bool,
    /// Override output.scalars_every (steps between scalar samples, ≥ 1).
    #[arg(long)]
    scalars_every: Option<u64>,
    /// Override output.slice_interval (a/U0 between mid-plane slices; 0 = none).
    #[arg(long)]
    slice_interval: Option<f64>,
    /// Override output.mesh_interval (a/U0 between membrane mesh frames; 0 = none).
    #[arg(long)]
    mesh_interval: Option<f64>,
    /// Set any case field, KEY=VALUE with a dotted key (repeatable), before the other
    /// overrides: e.g. `--set numerics.mesh_mobility=0.1 --set capsule.bending_stencil=one-ring`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

impl From<OverrideArgs> for Overrides {
    fn from(a: OverrideArgs) -> Overrides {
        Overrides {
            cells_per_diameter: a.cells_per_diameter,
            mesh_level: a.mesh_level,
            force_area: a.force_area,
            mirror_z: a.mirror_z,
            scalars_every: a.scalars_every,
            slice_interval: a.slice_interval,
            mesh_interval: a.mesh_interval,
            set: a.set,
        }
    }
}

/// Entry point; returns the process exit code.
pub fn main() -> i32 {
    let cli = Cli::parse();
    match dispatch(cli) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e:#}");
            if e.downcast_ref::<Interrupted>().is_some() {
                return 130;
            }
            match e.downcast_ref::<Error>() {
                Some(Error::Case { .. }) | Some(Error::Parse { .. }) | Some(Error::Log { .. }) => 2,
                Some(Error::Unstable { .. }) | Some(Error::Membrane(_)) => 3,
                _ => 1,
            }
        }
    }
}

/// The logs of `report` and `steady` ([`capsule_view::log::reader::read_capsule_logs`]), with a
/// note on stderr for each one cut short.
fn read_capsule_logs(paths: &[PathBuf]) -> Result<Vec<(PathBuf, capsule_view::log::Log)>> {
    let runs = capsule_view::log::reader::read_capsule_logs(paths)?;
    for (p, log) in &runs {
        if let Some(n) = capsule_view::log::reader::cut_short_note(p, log) {
            eprintln!("{n}");
        }
    }
    Ok(runs)
}

fn load(path: &Path, over: &Overrides) -> Result<Case> {
    Ok(over.load(path)?)
}

fn dispatch(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Check { case, over } => {
            let over = Overrides::from(over);
            let c = load(&case, &over)?;
            for line in c.describe(&case)? {
                out!("{line}");
            }
            Ok(())
        }
        Command::Run { case, viewer, mcap, over, t_end, plain, no_record, reliability } => {
            let over = Overrides::from(over);
            let mut c = load(&case, &over)?;
            if let Some(t) = t_end {
                c.stop.t_end = t;
                c.validate()?;
            }
            let sinks = if no_record { None } else { Some(Sinks { viewer, mcap }) };
            run(&c, &case, sinks, plain, &reliability)
        }
        Command::Replay { mcap, viewer, force } => {
            let name = mcap.file_name().map(|n| n.to_string_lossy().to_string()).unwrap_or_default();
            let stem = name.strip_suffix(".mcap").unwrap_or(&name);
            let target = viewer.target(mcap.with_file_name(format!("{stem}.replay.rrd")));
            if let Target::Save(p) = &target {
                refuse_existing(p, "the Rerun recording", force)?;
            }
            let log = capsule_view::log::read(&mcap)?;
            let s = capsule_view::record::from_log::to_rerun(&log, &target, &viewer.open_tab)?;
            out!(
                "replayed {} series ({} samples), {} outline frames, {} passage(s) marked{}",
                s.series,
                s.samples,
                s.outline_frames,
                s.passages,
                if log.truncated { " (the log was cut short: everything before the cut)" } else { "" }
            );
            for n in &s.notes {
                out!("  note: {n}");
            }
            if let Target::Save(p) = &target {
                out!("  rerun recording       {}", p.display());
            }
            Ok(())
        }
        Command::Sweep { cases, jobs, out, checkpoint_every, results, over, emit_slurm, slurm_cpus, slurm_time } => {
            let over = Overrides::from(over);
            if !(1..=64).contains(&jobs) {
                anyhow::bail!("--jobs {jobs}: allowed 1..=64");
            }
            if !(checkpoint_every.is_finite() && checkpoint_every > 0.0) {
                anyhow::bail!("--checkpoint-every {checkpoint_every}: allowed a finite simulated time > 0 (a/U0)");
            }
            let list = sweep::plan(&cases, &out, &over)?;
            let exe = std::env::current_exe().context("locating the capsule-view executable")?;
            if let Some(dir) = emit_slurm {
                let script = sweep::emit_slurm(
                    &exe,
                    &dir,
                    &list,
                    &out,
                    &over,
                    &sweep::SlurmOptions { cpus: slurm_cpus, time: slurm_time, checkpoint_every, results },
                )?;
                out!("wrote {} ({} array tasks) and {}", script.display(), list.len(), dir.join("cases.txt").display());
                return Ok(());
            }
            // Ctrl-C reaches the running cases too (one process group): they stop with a
            // checkpoint, and the sweep starts no further case; twice: quit at once
            let interrupt = Arc::new(AtomicBool::new(false));
            if let Err(e) = on_ctrl_c(
                &interrupt,
                "the running cases stop at a checkpoint, no further case starts; again to quit at once",
            ) {
                eprintln!("warning: no Ctrl-C handler ({e}); Ctrl-C ends the sweep without its table");
            }
            let start = std::time::Instant::now();
            let results = sweep::run(&exe, &list, jobs, &over, Some(checkpoint_every), results.as_deref(), &interrupt)?;
            let failed = results.iter().filter(|(_, o)| matches!(o, sweep::Outcome::Failed { .. })).count();
            let interrupted = results.iter().filter(|(_, o)| o.is_interrupted()).count();
            let table = sweep::summary_table(&list, &results, start.elapsed().as_secs_f64());
            print!("{table}");
            let summary = out.join("sweep-summary.md");
            // a sweep that only skipped committed cases has not made OUT
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            std::fs::write(&summary, &table).with_context(|| format!("writing {}", summary.display()))?;
            if failed > 0 {
                anyhow::bail!("{failed} of {} runs failed; their logs are in {}", results.len(), out.display());
            }
            if interrupted > 0 {
                return Err(Interrupted(format!(
                    "sweep interrupted: {interrupted} of {} cases to go; run the same command again to continue",
                    results.len()
                ))
                .into());
            }
            Ok(())
        }
        Command::Report { mcaps, out } => {
            let runs = read_capsule_logs(&mcaps)?;
            let (rows, notes) = capsule_view::analysis::summary::summarize(&runs);
            for n in &notes {
                eprintln!("note: {n}");
            }
            capsule_view::analysis::summary::write_summary(&out, &rows)?;
            let plots = capsule_view::analysis::report::write_plots(&out, &runs, &rows)?;
            out!("| run | capsule | Veq | t0 | Vmin/Vref | Vmax/Vref | Amax | t(Amax) − t0 | σ2 max peak | norm. |");
            out!("|---|---|---|---|---|---|---|---|---|---|");
            let o = |v: Option<f64>| v.map_or_else(|| "—".to_string(), |v| format!("{v:.4}"));
            // the legend names: runs of one case told apart (resolution, level, force weighting, file)
            let labels = capsule_view::analysis::summary::run_labels(&runs);
            let label = |run: &str| {
                runs.iter()
                    .position(|(p, _)| p.display().to_string() == run)
                    .map_or(run.to_string(), |i| labels[i].clone())
            };
            for r in &rows {
                let p = &r.passage;
                out!(
                    "| {} | {} | {} | {:.2} | {} | {} | {:.4} | {:.2} | {:.3} | {:?} |",
                    label(&r.run),
                    p.capsule,
                    o(p.v_eq),
                    p.t0,
                    o(p.v_min_ratio),
                    o(p.v_max_ratio),
                    p.a_max,
                    p.t_amax,
                    p.sigma2_max_peak,
                    p.normalisation
                );
            }
            out!("wrote {} and {}", out.join("summary.json").display(), out.join("summary.csv").display());
            out!("plots (PNG + SVG + CSV of the data): {}", plots.charts.join(", "));
            for t in &plots.tables {
                out!("table: {}", t.display());
            }
            Ok(())
        }
        Command::Steady { mcaps, window, tol_a, tol_v, csv } => {
            use capsule_view::analysis::steady;
            let criteria = steady::Criteria { window, tol_a, tol_v };
            let runs = read_capsule_logs(&mcaps)?;
            let table = steady::table(&runs, &criteria);
            for line in &table.markdown {
                out!("{line}");
            }
            let lines = table.csv;
            if let Some(csv) = csv {
                std::fs::write(&csv, lines.join("\n") + "\n").with_context(|| csv.display().to_string())?;
                out!("wrote {}", csv.display());
            }
            Ok(())
        }
        Command::Modes {
            case,
            checkpoint,
            capsule,
            parts,
            operator,
            stencil,
            count,
            steps,
            no_mobility,
            dump,
            over,
        } => {
            let over = Overrides::from(over);
            use capsule_view::capsule::modes;
            use capsule_view::capsule::{BendingOperator, ForcePart};
            use capsule_view::membrane::Stencil;
            let mut case = load(&case, &over)?;
            if let Some(c) = case.capsule.as_mut() {
                if let Some(o) = &operator {
                    c.bending_operator = if o == "energy" { BendingOperator::Energy } else { BendingOperator::Fitted };
                }
                if let Some(st) = &stencil {
                    c.bending_stencil = if st == "one-ring" { Stencil::OneRing } else { Stencil::TwoRing };
                }
            }
            let ck = capsule_view::checkpoint::Checkpoint::read(&checkpoint)?;
            let mut sim = Simulation::resume(&case, ck.state)?;
            let (h, time) = (sim.fluid.geo.h, sim.fluid.time);
            let n_caps = sim.capsules.len();
            let cap = sim.capsules.get_mut(capsule).ok_or_else(|| {
                Error::case("--capsule", capsule, format!("an index below {n_caps} (capsules in the checkpoint)"))
            })?;
            let [head, tension] = modes::describe_state(cap, capsule, h, time)?;
            out!("{head}");
            if let Some(prefix) = &dump {
                let [triangles, nodes] = modes::state_tables(cap)?;
                std::fs::write(format!("{}.triangles.csv", prefix.display()), triangles)?;
                std::fs::write(format!("{}.nodes.csv", prefix.display()), nodes)?;
            }
            out!("{tension}");
            for line in modes::SPECTRA_HEAD {
                out!("{line}");
            }
            for name in &parts {
                // clap admits only the three names
                let part = ForcePart::from_name(name).unwrap_or(ForcePart::Total);
                for row in modes::spectra_rows(cap, part, count, steps, (!no_mobility).then_some(h))? {
                    out!("{row}");
                }
            }
            Ok(())
        }
        Command::Series { mcap, names, every } => {
            let log = capsule_view::log::read(&mcap)?;
            if let Some(n) = capsule_view::log::reader::cut_short_note(&mcap, &log) {
                eprintln!("{n}");
            }
            if names.is_empty() {
                for (name, series) in &log.series {
                    out!("{name}  ({} samples)", series.v.len());
                }
                return Ok(());
            }
            for line in capsule_view::log::reader::series_table(&mcap, &log, &names, every)? {
                out!("{line}");
            }
            Ok(())
        }
        Command::BenchMembrane(m) => {
            out!("force evaluations per second (1 thread / rayon):");
            out!("| level | nodes | elastic | bending (two-ring) | bending (one-ring) | elastic + bending |");
            out!("|---|---|---|---|---|---|");
            for l in m.levels {
                let r = bench::membrane(l, m.evals, m.repeats)?;
                out!(
                    "| {l} | {} | {:.0} / {:.0} | {:.0} / {:.0} | {:.0} / {:.0} | {:.0} / {:.0} |",
                    r.nodes,
                    r.elastic[0],
                    r.elastic[1],
                    r.bending[0],
                    r.bending[1],
                    r.bending_one_ring[0],
                    r.bending_one_ring[1],
                    r.both[0],
                    r.both[1]
                );
            }
            Ok(())
        }
        Command::BenchStress { out, reduced, only, t_end, jobs } => {
            use bench::stress;
            let mut points = if reduced { stress::reduced() } else { stress::matrix() };
            if let Some(o) = &only {
                points.retain(|p| p.name.contains(o.as_str()));
            }
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            let rows = stress::run(&out, points, jobs, t_end)?;
            let table = stress::table(&rows);
            let md = bench::batch::markdown(&stress::HEADER, &table);
            let bound = bench::batch::markdown(
                &["Ca", "Re", "level", "largest dt × that finished", "first stop"],
                &stress::boundary(&rows),
            );
            let reasons: String = rows
                .iter()
                .filter(|r| r.class != stress::Class::Finished)
                .map(|r| format!("* `{}`: {}\n", r.point.name, r.reason))
                .collect();
            let text = format!("{md}\n{bound}\nDiagnoses:\n\n{reasons}");
            bench::batch::write(&out, "stress.md", &text)?;
            bench::batch::write(&out, "stress.csv", &bench::batch::csv(&stress::HEADER, &table))?;
            out!("{text}");
            let bad: Vec<&str> = rows.iter().filter(|r| !r.passes()).map(|r| r.point.name.as_str()).collect();
            if !bad.is_empty() {
                anyhow::bail!("{} of {} points failed the stress criterion: {}", bad.len(), rows.len(), bad.join(", "));
            }
            out!(
                "all {} points finished or stopped with a diagnosis; outputs readable ({})",
                rows.len(),
                out.display()
            );
            Ok(())
        }
        Command::BenchAccuracy { case, out, cells_per_diameter, levels, dt, repeats, points } => {
            use bench::accuracy;
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            let pts = if points.is_empty() {
                accuracy::points(&cells_per_diameter, &levels, &dt)
            } else {
                points.iter().map(|p| accuracy::Point::parse(p)).collect::<capsule_view::error::Result<Vec<_>>>()?
            };
            let rows = accuracy::run(&case, &out, &pts, repeats)?;
            let mut text = bench::batch::markdown(&accuracy::HEADER, &accuracy::table(&rows));
            if let Some((ns, p)) = accuracy::observed_order(&rows) {
                let orders: Vec<String> = accuracy::METRICS
                    .iter()
                    .zip(p)
                    .map(|(m, p)| p.map_or(format!("{m} — (not monotone)"), |p| format!("{m} {p:.2}")))
                    .collect();
                text.push_str(&format!(
                    "\nObserved order from {} / {} / {} cells per diameter: {}\n",
                    ns[0],
                    ns[1],
                    ns[2],
                    orders.join(", ")
                ));
            }
            bench::batch::write(&out, "accuracy.md", &text)?;
            bench::batch::write(&out, "accuracy.csv", &bench::batch::csv(&accuracy::HEADER, &accuracy::table(&rows)))?;
            let title =
                format!("{}: error against wall time", case.file_stem().map_or("case".into(), |s| s.to_string_lossy()));
            if let Err(e) = accuracy::plot(&out, "accuracy_pareto", &title, &rows) {
                eprintln!("warning: no plot: {e}");
            }
            out!("{text}");
            Ok(())
        }
        Command::Bench { cells_across, re, steps, repeats, krylov } => {
            let krylov = match krylov.as_deref() {
                None => capsule_view::case::Solver::default().krylov,
                Some(name) => capsule_view::case::Krylov::from_name(name)
                    .ok_or_else(|| anyhow::anyhow!("--krylov {name}: expected off, pressure or all"))?,
            };
            let bw = bench::copy_bandwidth();
            out!("copy bandwidth (parallel, read+write): {:.2} GB/s", bw / 1e9);
            out!("| cells across | fluid cells | step [ms] | Mcell-updates/s | advection [ms] | viscous [ms] | projection [ms] | traffic/step [MB] | effective BW [GB/s] | % of copy | visc cycles (V or smoothing-only) | p V-cycles |");
            out!("|---|---|---|---|---|---|---|---|---|---|---|---|");
            for n in cells_across {
                let r = bench::run(n, re, krylov, 5, steps, repeats)?;
                let tb: u64 = r.stage_bytes.iter().sum();
                out!(
                    "| {} | {} | {:.1} | {:.2} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2} | {:.0}% | {:.1} | {:.1} |",
                    r.n_across,
                    r.cells,
                    r.step_seconds * 1e3,
                    r.cell_updates_per_second / 1e6,
                    r.stage_seconds.advection * 1e3,
                    r.stage_seconds.viscous * 1e3,
                    r.stage_seconds.projection * 1e3,
                    tb as f64 / 1e6,
                    r.bandwidth / 1e9,
                    100.0 * r.bandwidth / bw,
                    r.mean_viscous_cycles,
                    r.mean_pressure_cycles
                );
                let stage_bw = |b: u64, t: f64| b as f64 / t.max(1e-12) / 1e9;
                out!(
                    "|   by stage | | | | {:.2} GB/s | {:.2} GB/s | {:.2} GB/s | | | | | |",
                    stage_bw(r.stage_bytes[0], r.stage_seconds.advection),
                    stage_bw(r.stage_bytes[1], r.stage_seconds.viscous),
                    stage_bw(r.stage_bytes[2], r.stage_seconds.projection)
                );
            }
            Ok(())
        }
    }
}

/// The sink flags of `run`.
struct Sinks {
    viewer: ViewerArgs,
    mcap: Option<PathBuf>,
}

/// "stage 1.23 s (45%), …" of every stage that took time.
fn stage_line(profile: &Profile) -> String {
    let total = profile.total().max(1e-12);
    let stages: Vec<String> = profile
        .rows()
        .iter()
        .filter(|(_, v)| *v > 0.0)
        .map(|(k, v)| format!("{k} {v:.2} s ({:.0}%)", 100.0 * v / total))
        .collect();
    stages.join(", ")
}

/// Folder of the cached base flows ([`capsule_view::sim::base`]), relative to the working
/// directory.
pub const BASE_CACHE: &str = "recordings/base";

/// The base flow of a case that starts from it (`numerics.initial = "steady"`), read from
/// [`BASE_CACHE`] when a file there holds it for this case's [`base::base_case`], else computed
/// and written there; `None` for other cases.
/// With `numerics.window.base_cells_per_diameter`, the coarse grid's base flow is the cached
/// one, interpolated to the case's grid on every start (one projection).
fn cached_base_flow(case: &Case, progress: &mut dyn FnMut(&Progress)) -> Result<Option<FluidState>> {
    if case.numerics.initial != Initial::Steady {
        return Ok(None);
    }
    if let Some(c) = base::coarse_case(case) {
        let Some(coarse) = cached_base_flow(&c, progress)? else { return Ok(None) };
        let t = std::time::Instant::now();
        let fine = base::prolonged(case, &c, coarse)?;
        eprintln!(
            "  base flow interpolated from {} to {} cells per diameter ({:.1} s)",
            c.numerics.cells_per_diameter,
            case.numerics.cells_per_diameter,
            t.elapsed().as_secs_f64()
        );
        return Ok(Some(fine));
    }
    let d = base::base_case(case);
    let path = Path::new(BASE_CACHE).join(base::cache_name(case));
    if path.exists() {
        match Checkpoint::read(&path).and_then(|c| c.check_case(&d, &path).map(|_| c)) {
            Ok(c) => {
                eprintln!("  base flow from {} (t = {:.2} a/U0)", path.display(), c.state.fluid.time);
                return Ok(Some(c.state.fluid));
            }
            Err(e) => eprintln!("  base flow in {} not usable ({e}); computing it again", path.display()),
        }
    }
    eprintln!(
        "  computing the base flow (the case without capsules, to max|∂u/∂t| < {:.1e})",
        d.stop.steady_tol.unwrap_or(0.0)
    );
    let sim = base::base_run(case, progress)?;
    create_parent(&path)?;
    checkpoint::write(&d, None, &sim.view(), &path)?;
    eprintln!(
        "  base flow steady at t = {:.2} a/U0 after {} steps; saved to {}",
        sim.fluid.time,
        sim.fluid.steps,
        path.display()
    );
    Ok(Some(sim.fluid.state()))
}

/// This process's peak resident memory (Linux: VmHWM of /proc/self/status), MB.
fn peak_memory_mb() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let kb: f64 = s.lines().find_map(|l| l.strip_prefix("VmHWM:"))?.split_whitespace().next()?.parse().ok()?;
    Some(kb / 1024.0)
}

/// The file name of `p` without its last extension.
fn stem(p: &Path) -> String {
    p.file_stem().map(|s| s.to_string_lossy().to_string()).unwrap_or_else(|| "run".into())
}

/// Refuse to overwrite an existing output file unless `--force`.
fn refuse_existing(path: &Path, what: &str, force: bool) -> Result<()> {
    if !force && path.exists() {
        anyhow::bail!(
            "{what} {} exists; pass --force to overwrite it, or choose another path (--save, --mcap, --checkpoint)",
            path.display()
        );
    }
    Ok(())
}

/// Create the folder of an output file.
fn create_parent(p: &Path) -> Result<()> {
    if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating the output folder {}", dir.display()))?;
    }
    Ok(())
}

fn run(case: &Case, case_path: &Path, sinks: Option<Sinks>, plain: bool, rel: &RunReliability) -> Result<()> {
    let resolved = case.resolve()?;
    if !(rel.flush_every.is_finite() && rel.flush_every > 0.0) {
        anyhow::bail!("--flush-every {}: allowed a finite number of seconds > 0", rel.flush_every);
    }
    if let Some(t) = rel.checkpoint_every.filter(|t| !(t.is_finite() && *t > 0.0)) {
        anyhow::bail!("--checkpoint-every {t}: allowed a finite simulated time > 0 (a/U0)");
    }
    // the saved run to continue: read and checked before anything is written
    let resumed = match &rel.resume {
        Some(p) => {
            let c = Checkpoint::read(p)?;
            c.check_case(case, p)?;
            if c.state.fluid.time >= case.stop.t_end * (1.0 - 1e-12) {
                anyhow::bail!(
                    "the checkpoint {} is at t = {} a/U0, not before stop.t_end = {}: pass a larger --t-end to extend the run",
                    p.display(),
                    c.state.fluid.time,
                    case.stop.t_end
                );
            }
            Some((p.clone(), c))
        }
        None => None,
    };
    let default_rrd = match &resumed {
        Some((p, c)) => p.with_file_name(format!("{}.resume-{:06}.rrd", stem(p), c.state.fluid.steps)),
        None => PathBuf::from("recordings").join(format!("{}.rrd", case.name)),
    };
    let mut rec = Recorders::default();
    let mut rrd = None;
    let mut mcap_path = None;
    let mut target = None;
    if let Some(Sinks { viewer, mcap }) = &sinks {
        let t = viewer.target(default_rrd.clone());
        if let Target::Save(p) = &t {
            rrd = Some(p.clone());
        }
        mcap_path = Some(mcap.clone().unwrap_or_else(|| rrd.as_ref().unwrap_or(&default_rrd).with_extension("mcap")));
        target = Some(t);
    }
    let display = Display {
        open_tabs: sinks.as_ref().map(|s| s.viewer.open_tab.clone()).unwrap_or_default(),
        ..Display::from_case(case)
    };
    rerun_sink::check_open_tabs(&display)?;
    let ckpt_path = rel
        .checkpoint
        .clone()
        .unwrap_or_else(|| rrd.as_ref().or(mcap_path.as_ref()).unwrap_or(&default_rrd).with_extension("ckpt"));
    // nothing is overwritten unless asked (the checkpoint being resumed from may be reused)
    if let Some(p) = &rrd {
        refuse_existing(p, "the Rerun recording", rel.force)?;
    }
    if let Some(p) = &mcap_path {
        refuse_existing(p, "the MCAP log", rel.force)?;
    }
    if resumed.as_ref().map(|(p, _)| p) != Some(&ckpt_path) {
        refuse_existing(&ckpt_path, "the checkpoint", rel.force)?;
    }
    // the first part's log, up to the checkpoint, read before any file is created
    let mut prefix = None;
    if let (Some((_, c)), Some(_)) = (&resumed, &mcap_path) {
        match c.mcap.as_ref().map(PathBuf::from) {
            Some(old) if old.exists() => {
                prefix = Some((old.clone(), capsule_view::log::format::read_prefix(&old, c.state.fluid.steps)?))
            }
            Some(old) => eprintln!(
                "warning: the log of the first part ({}) is gone; the new log starts at step {}",
                old.display(),
                c.state.fluid.steps
            ),
            None => {}
        }
    }
    for p in rrd.iter().chain(mcap_path.iter()).chain(std::iter::once(&ckpt_path)) {
        create_parent(p)?;
    }
    if let (Some(target), Some(mp)) = (&target, &mcap_path) {
        let live = !matches!(target, Target::Save(_));
        rec.rerun = match RerunSink::open(target, &case.name, display) {
            Ok(r) => Some(r),
            Err(e) if live => {
                eprintln!("warning: no Rerun viewer ({e}); the run goes on and writes the MCAP log only");
                None
            }
            Err(e) => return Err(e.into()),
        };
        let mut meta = log_meta::run_metadata(case, resolved.n_across);
        if let Some((p, c)) = &resumed {
            log_meta::mark_resumed(&mut meta, p, c.state.fluid.steps);
        }
        let mut m = McapSink::create(mp, meta)?;
        if let Some((old, msgs)) = &prefix {
            m.write_raw(msgs)?;
            eprintln!("  copied {} messages of {} (up to the checkpoint's step)", msgs.len(), old.display());
        }
        rec.mcap = Some(m);
    }
    rec.checkpoint = Some(CheckpointTarget { path: ckpt_path.clone(), case: case.clone(), written: 0 });
    rec.flush_every = Some(std::time::Duration::from_secs_f64(rel.flush_every));
    let case_text = format!(
        "# {}\n\n{}\n\nRe = {}, {} cells across W = 3a (h = {:.4} a), {} fluid cells.",
        case.name, case.description, case.physics.re, resolved.n_across, resolved.h, resolved.cells
    );
    rec.begin(&resolved.geometry, &case_text, case.output.walls)?;
    if rec.rerun.is_none() && rec.mcap.is_none() {
        eprintln!("  --no-record: no recording, no log");
    }

    eprintln!(
        "capsule-view: case {} — {} fluid cells ({} across), Re = {}, t_end = {}",
        case.name, resolved.cells, resolved.n_across, case.physics.re, case.stop.t_end
    );
    let tty = std::io::stderr().is_terminal() && !plain;
    let bar = if tty {
        let pb = indicatif::ProgressBar::new((case.stop.t_end * 1000.0).ceil() as u64);
        let style = indicatif::ProgressStyle::with_template("{bar:40} t = {msg} [{elapsed_precise} < {eta_precise}]")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
        pb.set_style(style);
        Some(pb)
    } else {
        None
    };
    let mut last_line = std::time::Instant::now();
    let mut last_frac = -1.0;
    let mut report = |p: &Progress| {
        if let Some(b) = &bar {
            b.set_position((p.time * 1000.0) as u64);
            b.set_message(format!("{:.3}/{} (step {}, dt {:.2e})", p.time, p.t_end, p.step, p.dt));
        } else {
            let frac = p.time / p.t_end;
            if last_line.elapsed().as_secs_f64() >= 10.0 || frac - last_frac >= 0.1 || frac >= 1.0 {
                let eta = if frac > 0.0 { p.wall_seconds * (1.0 - frac) / frac } else { 0.0 };
                eprintln!(
                    "  step {:>7}  t = {:>9.4} / {}  dt = {:.3e}  wall {:.1} s  eta {:.1} s",
                    p.step, p.time, p.t_end, p.dt, p.wall_seconds, eta
                );
                last_line = std::time::Instant::now();
                last_frac = frac;
            }
        }
    };
    let mut sim = match resumed {
        Some((p, c)) => {
            eprintln!(
                "  resuming from {} at step {}, t = {:.6} a/U0",
                p.display(),
                c.state.fluid.steps,
                c.state.fluid.time
            );
            let base = cached_base_flow(case, &mut report)?;
            Simulation::resume_with_base(case, c.state, base)?
        }
        None => {
            if let Some((r, t)) = case.release.as_ref().and_then(|r| r.prerelax.map(|t| (r, t))) {
                eprintln!(
                    "  pre-relaxing the capsule in a periodic duct of length {} a to t = {t} a/U0",
                    r.prerelax_length
                );
            }
            let base = cached_base_flow(case, &mut report)?;
            Simulation::from_case_with_base(case, base, &mut report)?
        }
    };
    sim.checkpoint_every = rel.checkpoint_every;
    sim.checkpoint_at_end = rel.checkpoint.is_some();
    // Ctrl-C (or SIGTERM): stop after the current step with a checkpoint; twice: quit at once
    let stop_flag = Arc::new(AtomicBool::new(false));
    match on_ctrl_c(&stop_flag, "stopping after this step (a checkpoint is written); again to quit at once") {
        Ok(()) => sim.interrupt = Some(stop_flag),
        Err(e) => eprintln!("warning: no Ctrl-C handler ({e}); Ctrl-C ends the run without a checkpoint"),
    }
    let result = sim.run(&mut rec, &mut report);
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    // the stage profile of whatever ran (also of a run that stopped unstable)
    let profile = sim.profile;
    if let Some(m) = rec.mcap.as_mut() {
        let meta = log_meta::profile_record(&profile.rows(), sim.fluid.steps);
        if let Err(e) = m.metadata(log_meta::PROFILE_RECORD, meta) {
            eprintln!("error: writing the profile to the MCAP log: {e}");
        }
    }
    // flush everything whatever happened
    let closed = match rec.finish() {
        Ok(w) => {
            w.iter().for_each(|w| eprintln!("warning: {w}"));
            Ok(())
        }
        Err(e) => Err(e),
    };
    if let Some(mb) = peak_memory_mb() {
        out!("  peak memory           {mb:.0} MB");
    }
    let written = rec.checkpoint.as_ref().map_or(0, |c| c.written);
    // a run that stopped early (unstable, interrupted, an error) prints its profile here; a
    // completed one below, with its summary
    if !matches!(&result, Ok(s) if s.stop != StopReason::Interrupted) && profile.total() > 0.0 {
        out!("  time by stage         {}", stage_line(&profile));
    }
    let summary = result?;
    // a log that could not be closed (a full disk) fails the run
    closed.context("closing the MCAP log")?;
    if summary.stop == StopReason::Interrupted {
        let mut msg = format!(
            "interrupted at step {} (t = {:.6} a/U0): checkpoint {}; the recordings are closed and readable",
            sim.fluid.steps,
            sim.fluid.time,
            ckpt_path.display()
        );
        msg.push_str(&format!(
            "\n  continue with: capsule-view run {} --resume {}",
            case_path.display(),
            ckpt_path.display()
        ));
        return Err(Interrupted(msg).into());
    }
    if sim.fluid.steps == summary.steps {
        out!("done: {:?} after {} steps", summary.stop, summary.steps);
    } else {
        // a resumed run: the count from t = 0, and this part's (the wall time below is its own)
        out!("done: {:?} at step {} ({} steps in this part)", summary.stop, sim.fluid.steps, summary.steps);
    }
    out!("  simulated time        {:.4} a/U0", summary.sim_time);
    out!("  wall time             {:.2} s", summary.wall_seconds);
    out!("  cell updates / s      {:.3e} ({} cells)", summary.cell_updates_per_second, summary.cells);
    out!("  time by stage         {}", stage_line(&summary.profile));
    for c in &sim.capsules {
        if let Ok(s) = c.scalars() {
            out!(
                "  capsule {}             V = {:.4} U0, σ2 max {:.4} Gs, volume drift {:+.2e} (uncorrected)",
                c.id,
                s.speed,
                s.sigma2_max,
                s.volume_drift
            );
        }
    }
    if sim.max_near_wall > 0 {
        out!(
            "  warning               up to {} membrane nodes in one step were closer than 2 cells to a wall (their kernel crossed it; see solver/near_wall_nodes)",
            sim.max_near_wall
        );
    }
    if let Some(p) = &rrd {
        out!("  rerun recording       {}", p.display());
    }
    if let Some(p) = &mcap_path {
        out!("  mcap log              {}", p.display());
    }
    if written > 0 {
        out!("  checkpoint            {} (written {written} times)", ckpt_path.display());
    }
    Ok(())
}
