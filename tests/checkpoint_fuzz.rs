//! A fuzz target for checkpoints, run as a test: random bytes, and mutations of a valid checkpoint
//! (single-bit flips, byte overwrites, cuts) with the checksum put right after the mutation so that they
//! reach the body's decoder and the engine's own checks. Every case must end, within seconds, in a resumed
//! engine that steps or in a named error: never a panic or a hang. The cases come from a fixed seed, so a
//! failure names a case that repeats.
#![allow(clippy::unwrap_used)] // a failed unwrap in a test is a failed test

use rand::{RngExt, SeedableRng};
use std::path::Path;
use std::process::Command;
use std::sync::Arc;
use std::time::Duration;
use vibrobowl::scene::Scene;

/// The checksum of the format (src/io/checkpoint.rs): FNV-1a 64 of the body.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

/// Bytes before the body: magic, format version (u32), crate version (u16 length + text).
fn header_len(bytes: &[u8]) -> usize {
    let len = u16::from_le_bytes([bytes[19], bytes[20]]) as usize;
    21 + len
}

/// `body` framed as a checkpoint with `header` and a matching checksum.
fn framed(header: &[u8], body: &[u8]) -> Vec<u8> {
    [header, body, &fnv1a(body).to_le_bytes()].concat()
}

#[derive(Debug, PartialEq)]
enum Outcome {
    /// Refused before the engine saw it (magic, version, checksum, or a body that does not decode).
    File,
    /// Refused by the engine's checks of the state.
    Engine,
    /// Loaded, and 20 steps ran (or stopped with a named error such as a blow-up).
    Ran,
}

fn resume(scene: &Scene, path: &Path) -> Outcome {
    let Ok(ck) = vibrobowl::runner::checkpoint::read(path, 1 << 30) else { return Outcome::File };
    let world = vibrobowl::runner::build_world(scene).expect("the scene builds");
    let mut stepper = vibrobowl::runner::build_stepper(scene, world, 1);
    if stepper.load_state(&ck.engine).is_err() {
        return Outcome::Engine;
    }
    let _ = stepper.step_n(20);
    Outcome::Ran
}

#[test]
fn no_checkpoint_bytes_panic_or_hang_the_resume() {
    let dir = tempfile::tempdir().unwrap();
    let small = format!("{}/presets/bowl-small.toml", env!("CARGO_MANIFEST_DIR"));
    let set = ["fill.count=40"];
    let st = Command::new(env!("CARGO_BIN_EXE_vibrobowl"))
        .args(["run", "--headless", "--quiet", &small, "--set", set[0], "--duration", "0.02", "--checkpoint-every", "0.01"])
        .arg("--out")
        .arg(dir.path())
        .status()
        .unwrap();
    assert!(st.success());
    let good = std::fs::read(dir.path().join("checkpoint.vbck")).unwrap();
    let scene = Arc::new(Scene::load(Path::new(&small), &set.map(String::from)).unwrap());
    let (head, body) = good.split_at(header_len(&good));
    let body = &body[..body.len() - 8];

    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2026);
    let mut cases: Vec<(String, Vec<u8>)> = Vec::new();
    for k in 0..150 {
        let n = rng.random_range(0..4096usize);
        let noise: Vec<u8> = (0..n).map(|_| rng.random()).collect();
        // half of them behind a valid header, so they reach the checksum and (framed) the decoder
        let bytes = match k % 3 {
            0 => noise,
            1 => [head, &noise[..]].concat(),
            _ => framed(head, &noise),
        };
        cases.push((format!("random {k} ({n} bytes)"), bytes));
    }
    for k in 0..400 {
        let bit = if k < 200 { k * body.len() * 8 / 200 } else { rng.random_range(0..body.len() * 8) };
        let mut b = body.to_vec();
        b[bit / 8] ^= 1 << (bit % 8);
        cases.push((format!("bit {bit} flipped"), framed(head, &b)));
    }
    // a float's top exponent bit (0x40 of its last byte) at every byte: a coordinate of ~1e300, say,
    // which would size the neighbour grid for ever
    for at in 0..body.len() {
        let mut b = body.to_vec();
        b[at] ^= 0x40;
        cases.push((format!("byte {at} ^ 0x40"), framed(head, &b)));
    }
    for _ in 0..120 {
        let (at, len) = (rng.random_range(0..body.len()), rng.random_range(1..16usize));
        let mut b = body.to_vec();
        for x in b.iter_mut().skip(at).take(len) {
            *x = rng.random();
        }
        cases.push((format!("{len} bytes at {at} overwritten"), framed(head, &b)));
    }
    for _ in 0..40 {
        let cut = rng.random_range(0..body.len());
        cases.push((format!("cut to {cut} bytes"), framed(head, &body[..cut])));
    }
    // the unmutated file resumes: the harness itself reaches the engine
    cases.push(("unmutated".into(), good.clone()));

    let mut counts = [0usize; 3];
    for (k, (name, bytes)) in cases.into_iter().enumerate() {
        let path = dir.path().join(format!("case{k}.vbck"));
        std::fs::write(&path, &bytes).unwrap();
        let (tx, rx) = std::sync::mpsc::channel();
        let scene = scene.clone();
        let worker = std::thread::spawn(move || {
            let _ = tx.send(resume(&scene, &path));
        });
        // 20 s: a case takes milliseconds; a hang (a grid sized by an absurd coordinate) never ends
        match rx.recv_timeout(Duration::from_secs(20)) {
            Ok(o) => {
                if name == "unmutated" {
                    assert_eq!(o, Outcome::Ran, "the valid checkpoint did not resume");
                }
                counts[o as usize] += 1;
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => panic!("case {name}: the resume hangs"),
            Err(_) => panic!("case {name}: the resume panicked ({:?})", worker.join().err().and_then(|e| e.downcast_ref::<String>().cloned())),
        }
    }
    // the mutations reached past the decoder: the engine checked (or ran) some of them
    assert!(counts[1] + counts[2] > 20, "outcomes (file, engine, ran): {counts:?}");
    eprintln!("outcomes (refused as a file, refused by the engine, ran): {counts:?}");
}
