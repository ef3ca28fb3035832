//! The command line: thin, it parses and hands over to the library.

use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Debug, Parser)]
#[command(name = "vibrobowl", version, about = "DEM simulator of a bowl-type vibratory finishing machine")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a scene. Headless (--headless) writes timeseries.csv, particles.csv and summary.json to --out.
    Run {
        /// Scene preset (TOML).
        scene: PathBuf,
        /// Run without a window (the only mode of a build without the `gui` feature).
        #[arg(long)]
        headless: bool,
        /// Output folder.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Simulated seconds of the run stage (default: the scene's `duration`).
        #[arg(long, allow_negative_numbers = true)]
        duration: Option<f64>,
        /// Worker threads (default: every core this machine has; results are identical for any count).
        #[arg(long, default_value_t = vibrobowl::runner::every_core())]
        threads: usize,
        /// The engine: cpu, gpu (wgpu compute shaders, single precision; where no adapter or the scene's
        /// models are missing it says why and runs on the CPU), or auto (gpu on a hardware GPU adapter,
        /// else cpu). cpu by default, so that batch results are f64 and the same on every machine.
        #[arg(long, value_enum, default_value_t = vibrobowl::runner::Backend::Cpu)]
        backend: vibrobowl::runner::Backend,
        /// Override a scene key, e.g. --set materials[0].friction=0.5 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
        /// Replace the outputs of another run in --out (else such a folder is refused).
        #[arg(long)]
        overwrite: bool,
        /// Start from the settled.json of an earlier run (skips the fill and settle).
        #[arg(long, value_name = "FILE")]
        start_from: Option<PathBuf>,
        /// With --start-from: let the bed settle again under this scene's contact parameters before the
        /// spin (as the fill's settle stage), for a state settled with another stiffness or friction.
        #[arg(long, requires = "start_from")]
        resettle: bool,
        /// Write DIR/checkpoint.vbck every SECS of simulated run time.
        #[arg(long, allow_negative_numbers = true, value_name = "SECS")]
        checkpoint_every: Option<f64>,
        /// Continue from a checkpoint; give the same scene, --set values and --out as the run that wrote it.
        #[arg(long, value_name = "FILE")]
        resume: Option<PathBuf>,
        /// Write ParaView frames (DIR/vtk/*.vtp, DIR/particles.pvd, DIR/walls.pvd) every SECS.
        #[arg(long, allow_negative_numbers = true, value_name = "SECS")]
        vtk_every: Option<f64>,
        /// Stream to Rerun: save=FILE.rrd, spawn (a viewer on PATH) or connect=ADDR (feature `rerun`).
        #[arg(long, value_name = "TARGET")]
        rerun: Option<String>,
        /// Simulated seconds between Rerun frames (default 1/30).
        #[arg(long, value_name = "SECS", default_value_t = 1.0 / 30.0)]
        rerun_every: f64,
        /// Log every K-th step instead of every --rerun-every seconds.
        #[arg(long, value_name = "K")]
        rerun_every_steps: Option<u64>,
        /// Contacts logged to Rerun: `mean` (the strong network: at or above each frame's mean contact
        /// force) or the smallest force in newtons.
        #[arg(long, value_name = "mean|NEWTONS", default_value = "mean")]
        rerun_contacts: String,
    },
    /// Validate a scene and print derived values (pair parameters, Rayleigh and contact times, dt, memory).
    Check {
        scene: PathBuf,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Print every scene key with its type, unit and default (docs/scene-reference.md, from the schema).
    SceneReference,
    /// Write a workpiece's surface as binary STL, in metres: `ring INNER OUTER HEIGHT`, `bar LENGTH WIDTH
    /// HEIGHT` (a closed box from the origin), `cylinder RADIUS HEIGHT` or `plate SIDE_X SIDE_Y` (an open
    /// square at z = 0).
    Part {
        #[arg(value_enum)]
        kind: PartKind,
        /// The part's dimensions [m].
        #[arg(required = true, num_args = 2..=3)]
        size: Vec<f64>,
        /// Segments round a ring, cylinder or bowl; squares a side of a plate.
        #[arg(long, default_value_t = 48)]
        segments: usize,
        #[arg(long)]
        out: PathBuf,
    },
    /// Throughput of the LIGGGHTS reference bed (shaken box), in particle-steps per second.
    Bench {
        /// Particle counts.
        #[arg(long, value_delimiter = ',', default_value = "10000")]
        particles: Vec<usize>,
        /// Thread counts to time.
        #[arg(long, value_delimiter = ',', default_value = "1,2")]
        threads: Vec<usize>,
        /// Settling steps before the shaking (the LIGGGHTS bench uses 16000).
        #[arg(long, default_value_t = 16000)]
        settle_steps: u64,
        /// Untimed shaking steps.
        #[arg(long, default_value_t = 2000)]
        warm_steps: u64,
        /// Timed shaking steps.
        #[arg(long, default_value_t = 4000)]
        timed_steps: u64,
        /// Also time the same bed without friction (mu = 0 through the history law, and the law with its
        /// tangential part off, which follow the same trajectories).
        #[arg(long, default_value_t = true, action = clap::ArgAction::Set)]
        frictionless: bool,
        /// Timed runs of each variant, interleaved; the median is reported.
        #[arg(long, default_value_t = 1)]
        repeats: usize,
        /// Also time two independent one-thread engines at once (each its own copy of the bed, nothing
        /// shared), interleaved with the other runs: what this machine gives two threads that never talk,
        /// the ceiling against which to read the 2 / 1 thread ratio on a shared or virtual machine.
        #[arg(long)]
        pair_ceiling: bool,
        /// Time a bowl preset instead of the box bed: its media count set to each `--particles`, filled as a
        /// dense lattice, settled for `--settle-steps`, then spun (drive on) for the warm and timed steps.
        #[arg(long)]
        scene: Option<std::path::PathBuf>,
        /// cpu, or gpu: the GPU engine on the box bed with plane walls, on whatever adapter it finds,
        /// named in the output.
        #[arg(long, value_enum, default_value_t = vibrobowl::runner::Backend::Cpu)]
        backend: vibrobowl::runner::Backend,
        /// With --backend gpu: steps between re-sorts of the spheres by cell on the device (0: never;
        /// default the engine's, 1000).
        #[arg(long)]
        sort_every: Option<u64>,
        /// With --backend gpu: the timed bed's spheres put in shuffled slots first (their order in memory
        /// unrelated to their places, as after long mixing), to time what the re-sort gives.
        #[arg(long)]
        shuffle: bool,
        /// Time a slider's change of operating point instead, on --scene (default
        /// presets/paper-part-fixtured.toml): the preset read again against its stored schema edited.
        #[arg(long)]
        slider: bool,
    },
    /// Numerical studies: error against run time, and stability on stiff and extreme cases.
    Study {
        #[command(subcommand)]
        study: StudyKind,
    },
    /// Operating-condition sweeps: `sweep SWEEP.toml --out DIR` runs (or, with --slurm, submits) every
    /// point; `sweep collect DIR` gathers the finished ones.
    #[command(args_conflicts_with_subcommands = true)]
    Sweep {
        #[command(subcommand)]
        action: Option<SweepAction>,
        /// The sweep file.
        file: Option<PathBuf>,
        #[arg(long, default_value = "out/sweep")]
        out: PathBuf,
        /// Worker processes (default: the sweep file's `workers`).
        #[arg(long)]
        workers: Option<usize>,
        /// Submit one Slurm job array instead of running locally.
        #[arg(long)]
        slurm: bool,
        /// With --slurm: write DIR/sweep.sbatch, do not submit.
        #[arg(long)]
        dry_run: bool,
    },
    /// Open the interactive app (needs a build with the `gui` feature); the default scene is
    /// presets/bowl-filled.toml.
    Gui {
        scene: Option<PathBuf>,
        /// Worker threads of the simulation (default: every core this machine has).
        #[arg(long, default_value_t = vibrobowl::runner::every_core())]
        threads: usize,
        /// The engine: auto (the GPU engine on a hardware GPU adapter, not a software rasteriser; else
        /// the CPU engine), cpu or gpu (see `run --backend`).
        #[arg(long, value_enum, default_value_t = vibrobowl::runner::Backend::Auto)]
        backend: vibrobowl::runner::Backend,
        /// Time the simulation for SECS without a window, then SECS with it, print both and close.
        #[arg(long, value_name = "SECS")]
        measure: Option<f64>,
    },
}

#[derive(Debug, Subcommand)]
pub enum StudyKind {
    /// Error against dt and wall time: Chung & Ooi impacts, the empty container, the small loaded bowl.
    Convergence {
        #[arg(long, default_value = "out/study-convergence")]
        out: PathBuf,
        /// A short ladder (for CI).
        #[arg(long)]
        quick: bool,
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Folder of the presets the study uses.
        #[arg(long, default_value = "presets")]
        presets: PathBuf,
    },
    /// A matrix of stiff and extreme cases, each classified stable or caught.
    Stability {
        #[arg(long, default_value = "out/study-stability")]
        out: PathBuf,
        #[arg(long)]
        quick: bool,
        #[arg(long, default_value = "presets")]
        presets: PathBuf,
    },
}

#[derive(Debug, Subcommand)]
pub enum SweepAction {
    /// Gather the finished points of DIR into results.csv, results.md and results.png.
    Collect {
        dir: PathBuf,
        /// Also plot these outputs, each to results_OUTPUT.png (circulation, rollover, amp_x, amp_z,
        /// tilt_x, the wall's impact_speed_mean|p50|p90 and normal_force_p50|p90|p99, or a surface
        /// metric NAME.METRIC such as ring.sliding_work_per_area_j_m2).
        #[arg(long = "plot", value_name = "OUTPUT")]
        plots: Vec<String>,
    },
    /// Run point INDEX of DIR/plan.json (what a Slurm array task does).
    RunPoint { dir: PathBuf, index: usize },
}

/// The shapes `vibrobowl part` makes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PartKind {
    Ring,
    Bar,
    Cylinder,
    Plate,
    /// The analytic bowl's trough (INNER OUTER radius, floor at z = 0) as a mesh: an STL bowl to start from.
    Bowl,
}
