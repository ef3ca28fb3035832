//! Running a scene: the engine on its backend, one [`Run`] state machine (fill, settle, parts in, ramp,
//! steady spin) that the headless loop ([`run_headless`]) and the live thread ([`live`]) both step, and
//! the outputs as [`Sink`]s.

pub mod bench;
pub mod checkpoint;
mod headless;
pub mod live;
pub mod outputs;
mod periods;
mod run;
mod settle;
pub mod sink;
pub mod snapshot;
pub mod state;

pub use headless::{MachineSummary, RunOptions, StageTimesSim, Summary, run_headless, run_headless_with};
pub use periods::PeriodLog;
pub use run::{EngineChoice, MachineSample, Moments, Resumed, Run, Stage, Start, machine_sample};
pub use settle::{SettleReport, settle};
pub use sink::{FrameClock, Marks, Sink, Sinks};

use crate::error::{Error, Result};
use crate::scene::Scene;
pub use crate::scene::build_world;
use crate::step::Stepper;
pub use crate::step::build_stepper;
use crate::world::World;

/// Which engine runs the step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// The CPU engine (f64, threads).
    #[default]
    Cpu,
    /// The wgpu compute-shader engine (f32; feature `gpu`), on any adapter, Mesa's lavapipe included.
    Gpu,
    /// The GPU engine where a hardware GPU adapter is at hand (not a software rasteriser such as
    /// lavapipe) and the scene is one it runs; else the CPU engine. The app's default.
    Auto,
}

/// The threads a run takes by default: every core this machine offers (the engine's results are the
/// same for any count), 1 where the count cannot be read, 256 (the most a run takes) at most.
pub fn every_core() -> usize {
    std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get).min(256)
}

/// The stepper on `backend`. The GPU engine needs the `gpu` feature, an adapter and a scene it runs;
/// where one is missing the CPU engine runs instead and the second value says why (for the user).
pub fn build_stepper_on(scene: &Scene, world: World, threads: usize, backend: Backend) -> (Box<dyn Stepper>, Option<String>) {
    build_stepper_on_device(scene, world, threads, backend, None)
}

/// The device a GPU engine is built on: its own (`None`), or one shared with a viewer that draws from the
/// engine's buffers.
#[cfg(feature = "gpu")]
pub type DeviceChoice<'a> = Option<&'a crate::gpu::SharedDevice>;
#[cfg(not(feature = "gpu"))]
pub type DeviceChoice<'a> = Option<&'a std::convert::Infallible>;

/// [`build_stepper_on`] with the GPU engine on a given device.
pub fn build_stepper_on_device(scene: &Scene, world: World, threads: usize, backend: Backend, device: DeviceChoice) -> (Box<dyn Stepper>, Option<String>) {
    match backend {
        Backend::Cpu => (build_stepper(scene, world, threads), None),
        #[cfg(feature = "gpu")]
        Backend::Gpu | Backend::Auto => {
            // auto takes the GPU engine on a hardware adapter only
            let auto = backend == Backend::Auto;
            let software = |a: &crate::gpu::AdapterInfo| auto && crate::gpu::is_software(a);
            let made = match device {
                Some(d) if software(&d.adapter) => Err(format!("{} is a software rasteriser", d.adapter.name)),
                Some(d) => {
                    crate::gpu::GpuEngine::with_device(scene, world.clone(), d.device.clone(), d.queue.clone(), d.adapter.clone()).map_err(|e| e.to_string())
                }
                None => crate::gpu::GpuEngine::new(scene, world.clone()).map_err(|e| e.to_string()),
            }
            .and_then(|e| if software(e.adapter()) { Err(format!("{} is a software rasteriser", e.adapter().name)) } else { Ok(e) });
            match made {
                Ok(e) => (Box::new(e), None),
                Err(why) if auto => (build_stepper(scene, world, threads), Some(format!("auto chose the CPU engine: {why}"))),
                Err(why) => (build_stepper(scene, world, threads), Some(format!("GPU backend unavailable: {why}; running on the CPU backend"))),
            }
        }
        #[cfg(not(feature = "gpu"))]
        Backend::Gpu => {
            let _ = device;
            (build_stepper(scene, world, threads), Some("this build has no GPU backend (build with `--features gpu`); running on the CPU backend".into()))
        }
        #[cfg(not(feature = "gpu"))]
        Backend::Auto => {
            let _ = device;
            (build_stepper(scene, world, threads), None)
        }
    }
}

/// The build that wrote a summary.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Program {
    pub name: &'static str,
    pub version: &'static str,
    /// `git rev-parse HEAD` of the source at build time (`-dirty` with uncommitted changes to tracked
    /// files; `unknown` outside a git checkout).
    pub commit: &'static str,
}

impl Program {
    pub const THIS: Program = Program { name: env!("CARGO_PKG_NAME"), version: env!("CARGO_PKG_VERSION"), commit: env!("VIBROBOWL_GIT_COMMIT") };
}

/// Set (by the command line's Ctrl-C handler) to stop a headless run between steps, with its outputs
/// complete up to there.
pub static INTERRUPTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

fn interrupted() -> Result<()> {
    if INTERRUPTED.load(std::sync::atomic::Ordering::Relaxed) || orphaned() {
        return Err(Error::Interrupted);
    }
    Ok(())
}

pub use crate::io::claim::PARENT_ENV;

/// Whether this run was started by a sweep that has since died (killed): it then stops between steps as
/// if interrupted, so that no orphan goes on writing beside the sweep's restart.
fn orphaned() -> bool {
    static PARENT: std::sync::OnceLock<Option<u32>> = std::sync::OnceLock::new();
    let parent = PARENT.get_or_init(|| std::env::var(PARENT_ENV).ok().and_then(|v| v.parse().ok()));
    parent.is_some_and(|p| std::os::unix::process::parent_id() != p)
}
