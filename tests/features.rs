//! What a plain `cargo test` leaves out says so: each feature-gated suite has a test here that uses its
//! feature where it is built and, without it, is listed as ignored with the command that runs it.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

#[test]
#[cfg_attr(
    not(feature = "rerun"),
    ignore = "tests/rerun.rs (the Rerun sink) needs the `rerun` feature: run the README's `cargo test --release --all-features`"
)]
fn the_rerun_sink_is_built_and_its_tests_run() {
    #[cfg(feature = "rerun")]
    assert!("save=out/x.rrd".parse::<vibrobowl::rerun_sink::RerunTarget>().is_ok() && "nowhere".parse::<vibrobowl::rerun_sink::RerunTarget>().is_err());
}

#[test]
#[cfg_attr(not(feature = "gui"), ignore = "tests/app.rs (the desktop app) needs the `gui` feature (on by default)")]
fn the_app_is_built_and_its_tests_run() {
    #[cfg(feature = "gui")]
    assert!(vibrobowl::app::scene_source(std::path::Path::new("presets/bowl-small.toml")).scene().is_ok());
}

#[test]
#[cfg_attr(not(feature = "gpu"), ignore = "tests/gpu.rs and tests/shaders.rs (the GPU backend) need the `gpu` feature (on by default)")]
fn the_gpu_backend_is_built_and_its_tests_run() {
    #[cfg(feature = "gpu")]
    assert!(!vibrobowl::gpu::every_spec().is_empty());
}
