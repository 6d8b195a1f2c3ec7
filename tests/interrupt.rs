//! Interruption and resumption: a real SIGINT to a child render, then --resume;
//! the result is bit-identical to an uninterrupted render. And the NaN guard.

mod common;

use common::*;
use glam::{Vec3, Vec4};
use std::process::Command;
use std::time::{Duration, Instant};

#[cfg(unix)]
#[test]
fn sigint_saves_a_checkpoint_and_resume_is_bit_identical() {
    // A render far too long to finish is interrupted with a real SIGINT; it saves K spp. The
    // same command with --resume and --spp K + 64 must equal an uninterrupted K + 64 render,
    // bit for bit (and with another thread count). The sample count is not part of the
    // checkpoint's key, so the test does not depend on how fast the machine is.
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let args = |out: &str, spp: u64, threads: &str| -> Vec<String> {
        [
            "render",
            "--size",
            "48x27",
            "--pass-spp",
            "2",
            "--quiet",
            "--threads",
            threads,
            "--spp",
            &spp.to_string(),
            "-o",
            out,
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    let (a, full) = (p("a.exr"), p("full.exr"));
    let long = args(&a, 1_000_000, "2");
    let ready = spawn_ready(&long.iter().map(String::as_str).collect::<Vec<_>>());
    // Ready: the handler is in place. A pass of 2 spp at 48×27 takes milliseconds; 300 ms lets
    // at least one end on a loaded machine, so that there is something to save.
    std::thread::sleep(Duration::from_millis(300));
    let (code, err) = ready.signal_and_wait("INT");
    assert_eq!(code, Some(130), "interrupted renders exit with 130: {err}");
    assert!(err.contains("interrupted: saved") && err.contains("--resume"), "{err}");
    let k: u64 =
        err.split("saved ").nth(1).and_then(|t| t.split(' ').next()).and_then(|n| n.parse().ok()).expect("saved K spp");
    assert!(k >= 2 && k.is_multiple_of(2), "{err}");
    let ckpt = format!("{a}.ckpt");
    assert!(std::path::Path::new(&a).is_file() && std::path::Path::new(&ckpt).is_file());
    let mut r = args(&a, k + 64, "2");
    r.extend(["--resume".to_string(), ckpt.clone()]);
    let t = Instant::now();
    let res = Command::new(env!("CARGO_BIN_EXE_relight")).args(&r).output().unwrap();
    assert!(res.status.success(), "{}", String::from_utf8_lossy(&res.stderr));
    eprintln!("interrupted at {k} spp; resume took {:?}", t.elapsed());
    assert!(!std::path::Path::new(&ckpt).exists(), "a completed resume removes its checkpoint");
    let res = Command::new(env!("CARGO_BIN_EXE_relight")).args(args(&full, k + 64, "1")).output().unwrap();
    assert!(res.status.success());
    assert_eq!(
        exr_channels(a.as_ref()),
        exr_channels(full.as_ref()),
        "resumed render differs from the uninterrupted one"
    );
}

#[test]
fn resume_refuses_other_settings_and_bad_checkpoints() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t.exr");
    let o = out.to_str().unwrap();
    let r = relight(&[
        "render",
        "--size",
        "16x16",
        "--spp",
        "64",
        "--pass-spp",
        "2",
        "--time-limit",
        "0",
        "--quiet",
        "-o",
        o,
    ]);
    assert_eq!(r.0, 0, "{}", r.2);
    assert!(r.2.contains("time limit reached") && r.2.contains("--resume"), "{}", r.2);
    let ckpt = format!("{o}.ckpt");
    // The interrupted render's command resumed from checkpoint `from`, with `other` flags.
    let resume = |from: &str, other: &[&str]| {
        let mut args = vec!["render", "--size", "16x16", "--spp", "64", "--quiet", "-o", o, "--resume", from];
        args.extend_from_slice(other);
        relight(&args)
    };
    // Other settings (seed; edge pixels split alike): refused.
    for other in [&["--seed", "5"][..], &["--uniform-split"]] {
        assert_clean_error(&resume(&ckpt, other), "other settings");
    }
    // A checkpoint of the same settings made by an older relight, whose key has no estimator
    // version (or another one): refused, since it would not continue to the same image.
    let bytes = std::fs::read(&ckpt).unwrap();
    let n = u32::from_le_bytes(bytes[8..12].try_into().unwrap()) as usize;
    let mut key: serde_json::Value = serde_json::from_slice(&bytes[12..12 + n]).unwrap();
    assert_eq!(key["estimator"], relight::integrator::ESTIMATOR_VERSION);
    for old in [None, Some(relight::integrator::ESTIMATOR_VERSION - 1)] {
        match old {
            None => key.as_object_mut().unwrap().remove("estimator"),
            Some(v) => key.as_object_mut().unwrap().insert("estimator".into(), v.into()),
        };
        let k = key.to_string();
        let mut b = bytes[..8].to_vec();
        b.extend_from_slice(&(k.len() as u32).to_le_bytes());
        b.extend_from_slice(k.as_bytes());
        b.extend_from_slice(&bytes[12 + n..bytes.len() - 8]);
        b.extend_from_slice(&relight::render::checkpoint::checksum(&b).to_le_bytes());
        let older = dir.path().join("older.ckpt");
        std::fs::write(&older, &b).unwrap();
        assert_clean_error(&resume(older.to_str().unwrap(), &[]), "by a relight that renders them differently");
    }
    // Not a checkpoint, and a truncated one.
    let junk = dir.path().join("junk.ckpt");
    std::fs::write(&junk, b"RLCKPT02\x05\0\0\0ab").unwrap();
    assert_clean_error(&resume(junk.to_str().unwrap(), &[]), "junk.ckpt");
    let mut bytes = std::fs::read(&ckpt).unwrap();
    bytes.truncate(bytes.len() - 10);
    std::fs::write(&junk, &bytes).unwrap();
    assert_clean_error(&resume(junk.to_str().unwrap(), &[]), "bytes of sums");
    // The right settings: resumes and completes.
    let r = resume(&ckpt, &[]);
    assert_eq!(r.0, 0, "{}", r.2);
}

#[test]
fn nan_radiance_is_dropped_and_counted() {
    use relight::integrator::{Background, Settings, Strategy, World};
    use relight::light::{EnvLight, EnvLightOptions, LightSelect};
    use relight::render::{render, RenderOptions};
    // A material whose emission is NaN (bypassing the importer's sanitising; a NaN base
    // colour is already clamped away by the BSDF) poisons every path that sees it: those
    // samples are dropped, counted, and the image stays finite.
    let mut scene = relight::scene::Scene::default();
    scene.materials.push(relight::scene::Material {
        base_color: Vec4::new(0.5, 0.5, 0.5, 1.0),
        emissive: Vec3::new(f32::NAN, 0.0, 0.0),
        metallic: 0.0,
        ..Default::default()
    });
    relight::scene::demo::sphere(Vec3::ZERO, 1.0, 16, 8).add_to(&mut scene, 0);
    let env = EnvLight::new(&relight::probe::CubeMap::constant(4, Vec3::ONE), EnvLightOptions::new());
    let world = World::build(scene, env, LightSelect::Power, Background::Probe);
    let cam = relight::scene::Camera::look_at("c", Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, 0.9);
    let o = RenderOptions {
        width: 16,
        height: 16,
        spp: 4,
        spp_per_pass: 4,
        time_limit: None,
        seed: 0,
        settings: Settings { strategy: Strategy::Mis, ..Settings::default() },
        sampler: Default::default(),
        progress: false,
    };
    let r = render(&world, &cam, &o);
    assert!(r.dropped > 0, "no sample was dropped");
    assert!(r.image.pixels.iter().all(|p| p.is_finite()));
}

fn load_bytes(b: &[u8]) -> relight::render::checkpoint::Accumulation {
    relight::render::checkpoint::load_bytes(b, std::path::Path::new("before")).unwrap()
}

#[cfg(unix)]
#[test]
fn sigint_within_a_long_pass_drops_the_pass_and_keeps_the_checkpoint_exact() {
    // Signals were once acted on only between passes, so a long --pass-spp ignored Ctrl-C.
    // Now the pass in flight stops at its next row and is dropped whole: resuming a 2-spp
    // checkpoint into one enormous pass and interrupting it leaves the checkpoint and the
    // image exactly as they were.
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let out = p("a.exr");
    let base = ["render", "--size", "48x27", "--quiet", "--threads", "2", "-o", &out];
    let mut first = base.to_vec();
    first.extend(["--spp", "4", "--pass-spp", "2", "--time-limit", "0"]);
    assert_eq!(relight(&first).0, 0);
    let ckpt = format!("{out}.ckpt");
    let (ckpt_before, image_before) = (std::fs::read(&ckpt).unwrap(), exr_channels(out.as_ref()));
    let mut long = base.to_vec();
    long.extend(["--spp", "4000000", "--pass-spp", "4000000", "--resume", &ckpt]);
    let interrupt = |args: &[&str]| {
        // Interrupted as soon as it says it renders: the one pass is 4M spp long, so the
        // signal lands within it whenever it comes.
        let ready = spawn_ready(args);
        let t = Instant::now();
        let (code, err) = ready.signal_and_wait("INT");
        // One row of 48 pixels at 4M spp is long; the render must stop within a row's time
        // of the rows in flight, not at the end of the pass (hours).
        assert!(t.elapsed() < Duration::from_secs(60), "took {:?} to stop", t.elapsed());
        (code, err)
    };
    let (code, err) = interrupt(&long);
    assert_eq!(code, Some(130), "{err}");
    assert!(err.contains("saved 2 of 4000000 spp"), "{err}");
    // The same samples; only the render's sample count in the header is the new command's.
    let (now, before) = (relight::render::checkpoint::load(ckpt.as_ref()).unwrap(), load_bytes(&ckpt_before));
    assert_eq!((now.film.sum, now.film.spp, now.film.first_sample), (before.film.sum, 2, 0), "the checkpoint changed");
    assert_eq!(now.spp_total, 4_000_000);
    assert_eq!(exr_channels(out.as_ref()), image_before, "the image changed");
    // Interrupted within the first pass of a new render: nothing to save, nothing written.
    let fresh = p("fresh.exr");
    let (code, err) =
        interrupt(&["render", "--size", "48x27", "--quiet", "--spp", "4000000", "--pass-spp", "4000000", "-o", &fresh]);
    assert_eq!(code, Some(130), "{err}");
    assert!(err.contains("before the first pass ended: nothing was written"), "{err}");
    assert!(!std::path::Path::new(&fresh).exists() && !std::path::Path::new(&format!("{fresh}.ckpt")).exists());
}
