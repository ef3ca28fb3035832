//! What a plain `cargo test` leaves out says so: each feature-gated suite has a test here that runs with
//! its feature and, without it, is listed as ignored with the command that runs it.

#[test]
#[cfg_attr(
    not(feature = "rerun"),
    ignore = "tests/rerun.rs (the Rerun sink) needs the `rerun` feature: run the README's `cargo test --release --all-features`"
)]
fn the_rerun_sink_is_built_and_its_tests_run() {
    assert!(cfg!(feature = "rerun"));
}

#[test]
#[cfg_attr(not(feature = "gui"), ignore = "tests/app.rs (the desktop app) needs the `gui` feature (on by default)")]
fn the_app_is_built_and_its_tests_run() {
    assert!(cfg!(feature = "gui"));
}

#[test]
#[cfg_attr(not(feature = "gpu"), ignore = "tests/gpu.rs and tests/shaders.rs (the GPU backend) need the `gpu` feature (on by default)")]
fn the_gpu_backend_is_built_and_its_tests_run() {
    assert!(cfg!(feature = "gpu"));
}
