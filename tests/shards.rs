//! Renders cut into tasks and put back together: sample shards (`--shard K/M`), tiles
//! (`--region`) and frames (`--frames`, `--turntable`), merged with `relight merge`. The merged
//! image must be the single render's, bit for bit; a wrong set of parts must be refused with
//! the files named.

mod common;

use common::{assert_clean_error, exr_channels, relight};
use std::path::{Path, PathBuf};

/// The demo at a small size with caustic photons, splitting and edge pixels on (the CLI's
/// defaults), 7 spp in passes of 2 so that shards end inside passes.
const RENDER: [&str; 9] = ["render", "--size", "40x24", "--spp", "7", "--pass-spp", "2", "--quiet", "--seed"];

fn run(args: &[&str]) {
    let r = relight(args);
    assert_eq!(r.0, 0, "{args:?}: {}", r.2);
}

/// Renders `extra` into `out` with the base settings and seed 3.
fn render(out: &Path, extra: &[&str]) {
    let mut a = RENDER.to_vec();
    a.push("3");
    a.extend(extra);
    a.extend(["-o", out.to_str().unwrap()]);
    run(&a);
}

fn merge(parts: &[PathBuf], out: &Path, extra: &[&str]) -> (i32, String, String) {
    let mut a = vec!["merge".to_string()];
    a.extend(parts.iter().map(|p| p.display().to_string()));
    a.extend(["-o".to_string(), out.display().to_string()]);
    a.extend(extra.iter().map(|s| s.to_string()));
    relight(&a.iter().map(String::as_str).collect::<Vec<_>>())
}

#[test]
fn shards_merge_to_the_single_render_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole.exr");
    render(&whole, &[]);
    let want = exr_channels(&whole);
    for m in [1usize, 2, 3, 7] {
        let mut parts: Vec<PathBuf> = (0..m)
            .map(|k| {
                let p = dir.path().join(format!("m{m}_{k}.rla"));
                // Alternate thread counts: a shard's sums do not depend on them either.
                let threads = if k % 2 == 0 { "1" } else { "2" };
                render(&p, &["--shard", &format!("{k}/{m}"), "--threads", threads]);
                p
            })
            .collect();
        // Any order: as given, reversed, rotated.
        for order in 0..3 {
            match order {
                1 => parts.reverse(),
                2 => parts.rotate_left(m / 2),
                _ => {}
            }
            let out = dir.path().join(format!("m{m}_{order}.exr"));
            let r = merge(&parts, &out, &[]);
            assert_eq!(r.0, 0, "{}", r.2);
            assert!(r.2.contains(&format!("7 of 7 spp, from {m} part")), "{}", r.2);
            assert_eq!(exr_channels(&out), want, "{m} shards, order {order}: not the single render");
        }
    }
    // PNG output is the single render's PNG.
    let png = dir.path().join("whole.png");
    render(&png, &[]);
    let out = dir.path().join("m.png");
    let parts: Vec<PathBuf> = (0..2).map(|k| dir.path().join(format!("m2_{k}.rla"))).collect();
    assert_eq!(merge(&parts, &out, &[]).0, 0);
    assert_eq!(std::fs::read(&out).unwrap(), std::fs::read(&png).unwrap());
}

#[test]
fn tiles_and_sharded_tiles_merge_to_the_single_render() {
    let dir = tempfile::tempdir().unwrap();
    let whole = dir.path().join("whole.exr");
    render(&whole, &[]);
    let mut parts = Vec::new();
    for (i, region, shards) in [(0, "0,0,40,10", 1), (1, "0,10,17,24", 3), (2, "17,10,40,24", 2)] {
        for k in 0..shards {
            let p = dir.path().join(format!("t{i}_{k}.rla"));
            render(&p, &["--region", region, "--shard", &format!("{k}/{shards}")]);
            parts.push(p);
        }
    }
    parts.reverse();
    let out = dir.path().join("tiles.exr");
    let r = merge(&parts, &out, &[]);
    assert_eq!(r.0, 0, "{}", r.2);
    assert!(r.2.contains("from 6 parts in 3 regions"), "{}", r.2);
    assert_eq!(exr_channels(&out), exr_channels(&whole));
    // A tile's file holds its pixels only: 48 bytes each, plus the header.
    let tile = std::fs::metadata(dir.path().join("t0_0.rla")).unwrap().len();
    assert!(tile > 40 * 10 * 48 && tile < 40 * 10 * 48 + 2048, "{tile}");
}

#[test]
fn merge_refuses_parts_that_do_not_make_one_render() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n);
    for k in 0..3 {
        render(&p(&format!("s{k}.rla")), &["--shard", &format!("{k}/3")]);
    }
    let seed4 = p("seed4.rla");
    let mut other = RENDER.to_vec();
    other.extend(["4", "--shard", "2/3", "-o", seed4.to_str().unwrap()]);
    run(&other);
    render(&p("tile.rla"), &["--region", "0,0,40,12"]);
    render(&p("short.rla"), &["--shard", "2/3", "--time-limit", "0"]);
    let out = p("o.exr");
    let refused = |parts: &[&str], extra: &[&str], needle: &str| {
        let parts: Vec<PathBuf> = parts.iter().map(|n| p(n)).collect();
        assert_clean_error(&merge(&parts, &out, extra), needle);
        assert!(!out.exists());
    };
    refused(&["s0.rla", "s1.rla", "seed4.rla"], &[], "s0.rla and ");
    refused(&["s0.rla", "s1.rla", "seed4.rla"], &[], "seed4.rla are parts of different renders (seed: 3 ≠ 4)");
    refused(&["s0.rla", "s2.rla"], &[], "shard 1 of 3 is missing");
    refused(&["s0.rla", "s1.rla", "s1.rla", "s2.rla"], &[], "are both shard 1/3");
    refused(&["s0.rla", "tile.rla"], &[], "they overlap without being the same tile");
    refused(&["tile.rla"], &[], "pixel 0,12 is in no region");
    refused(&["s0.rla", "s1.rla", "short.rla"], &[], "short.rla is partial: it holds 2 of the 3 samples of shard 2/3");
    refused(&["s0.rla", "s1.rla", "s2.rla"], &["--allow-partial", "--exposure", "nan"], "--exposure");
    // A part damaged after its header was read (a flipped bit in its sums): the checksum,
    // checked as the sums are read, refuses it and nothing is written.
    let mut b = std::fs::read(p("s2.rla")).unwrap();
    let n = b.len();
    b[n - 100] ^= 1;
    std::fs::write(p("flipped.rla"), b).unwrap();
    refused(
        &["s0.rla", "s1.rla", "flipped.rla"],
        &[],
        "flipped.rla: not a relight accumulation file: the checksum does not match",
    );
    // A part that does not exist, and an accumulation file as the output.
    refused(&["s0.rla", "gone.rla"], &[], "gone.rla: No such file");
    let parts: Vec<PathBuf> = ["s0.rla", "s1.rla", "s2.rla"].iter().map(|n| p(n)).collect();
    assert_clean_error(&merge(&parts, &p("out.rla"), &[]), "merge writes an image");
    // Not an accumulation file at all.
    std::fs::write(p("image.rla"), b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n").unwrap();
    refused(&["s0.rla", "image.rla"], &[], "image.rla: not a relight accumulation file: wrong magic");
    // A partial part when allowed: merged, and the count said.
    let parts: Vec<PathBuf> = ["s0.rla", "s1.rla", "short.rla"].iter().map(|n| p(n)).collect();
    let r = merge(&parts, &out, &["--allow-partial"]);
    assert_eq!(r.0, 0, "{}", r.2);
    assert!(r.2.contains("6 of 7 spp") && r.2.contains("has 6 of 7 samples per pixel"), "{}", r.2);
}

#[test]
fn a_partial_shard_resumed_merges_bit_identically() {
    // A task stopped after its first pass (a time limit of 0; a scheduler's SIGTERM takes the
    // same path, `interrupt_with_sigterm_keeps_the_shard`) leaves its accumulation file
    // partial; the same command with --resume completes it.
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n);
    render(&p("whole.exr"), &[]);
    for k in 0..2 {
        render(&p(&format!("s{k}.rla")), &["--shard", &format!("{k}/2")]);
    }
    let cut = p("cut.rla");
    render(&cut, &["--shard", "1/2", "--time-limit", "0"]);
    assert!(!relight::render::checkpoint::read_header(&cut).unwrap().is_complete());
    render(&cut, &["--shard", "1/2", "--resume", cut.to_str().unwrap()]);
    assert_eq!(std::fs::read(&cut).unwrap(), std::fs::read(p("s1.rla")).unwrap());
    // --resume auto, as a scheduler's rerun of the task gives it: with no part yet it starts
    // afresh; with a partial one it continues it.
    let auto = p("auto.rla");
    render(&auto, &["--shard", "1/2", "--resume", "auto"]);
    assert_eq!(std::fs::read(&auto).unwrap(), std::fs::read(p("s1.rla")).unwrap());
    render(&auto, &["--shard", "1/2", "--time-limit", "0"]);
    render(&auto, &["--shard", "1/2", "--resume", "auto"]);
    assert_eq!(std::fs::read(&auto).unwrap(), std::fs::read(p("s1.rla")).unwrap());
    // An image's own checkpoint, likewise: continued, then removed.
    let img = p("frame.exr");
    render(&img, &["--time-limit", "0"]);
    assert!(p("frame.exr.ckpt").is_file());
    render(&img, &["--resume", "auto"]);
    assert!(!p("frame.exr.ckpt").exists());
    assert_eq!(exr_channels(img.as_ref()), exr_channels(p("whole.exr").as_ref()));
    let out = p("o.exr");
    assert_eq!(merge(&[p("s0.rla"), cut], &out, &[]).0, 0);
    assert_eq!(exr_channels(out.as_ref()), exr_channels(p("whole.exr").as_ref()));
    // A checkpoint of another task is refused.
    let (s1, x) = (p("s1.rla"), p("x.rla"));
    let mut a = RENDER.to_vec();
    a.extend(["3", "--shard", "0/2", "--resume", s1.to_str().unwrap(), "-o", x.to_str().unwrap()]);
    assert_clean_error(&relight(&a), "the checkpoint is shard 1/2 of a 7-spp render, the render is shard 0/2");
}

#[cfg(unix)]
#[test]
fn interrupt_with_sigterm_keeps_the_shard() {
    // SIGTERM, as a scheduler's preemption sends, mid-way through a shard far too long to
    // finish: exit 130, the accumulation file holds whole passes, and merges when allowed.
    let dir = tempfile::tempdir().unwrap();
    let part = dir.path().join("p.rla");
    let args = ["render", "--size", "8x8", "--spp", "4000000", "--pass-spp", "4", "--quiet", "--shard", "1/2"];
    let ready = common::spawn_ready(&[&args[..], &["-o", part.to_str().unwrap()]].concat());
    // Ready; a pass of 4 spp on 8×8 pixels takes a millisecond, 300 ms lets some end.
    std::thread::sleep(std::time::Duration::from_millis(300));
    let (code, err) = ready.signal_and_wait("TERM");
    assert_eq!(code, Some(130), "{err}");
    assert!(err.contains("interrupted: saved") && err.contains("--resume"), "{err}");
    let h = relight::render::checkpoint::read_header(&part).unwrap();
    assert!(!h.is_complete() && h.spp >= 4 && h.spp.is_multiple_of(4) && h.first_sample == 2_000_000, "{h:?}");
}

#[test]
fn turntable_frames_are_the_renders_of_their_rotation() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n);
    let base = ["render", "--size", "24x16", "--spp", "2", "--quiet"];
    let go = |extra: &[&str], out: &Path| {
        let mut a = base.to_vec();
        a.extend(extra);
        a.extend(["-o", out.to_str().unwrap()]);
        run(&a);
    };
    go(&["--frames", "3..5", "--turntable", "30", "--rotate-y", "10"], &p("f_####.exr"));
    for k in 3..=5 {
        assert!(p(&format!("f_{k:04}.exr")).is_file());
    }
    // Frame 5 alone, and the plain render at its rotation (10 + 5 · 30 degrees): the same.
    go(&["--frame", "5", "--turntable", "30", "--rotate-y", "10"], &p("g_#.exr"));
    go(&["--rotate-y", "160"], &p("h.exr"));
    let f5 = exr_channels(p("f_0005.exr").as_ref());
    assert_eq!(f5, exr_channels(p("g_5.exr").as_ref()));
    assert_eq!(f5, exr_channels(p("h.exr").as_ref()));
    assert_ne!(f5, exr_channels(p("f_0004.exr").as_ref()));
    // An orbiting camera: frame 0 is the plain render; the others differ from it.
    go(&["--frames", "0..1", "--turntable", "90", "--turntable-camera"], &p("c_#.exr"));
    go(&[], &p("plain.exr"));
    assert_eq!(exr_channels(p("c_0.exr").as_ref()), exr_channels(p("plain.exr").as_ref()));
    assert_ne!(exr_channels(p("c_1.exr").as_ref()), exr_channels(p("plain.exr").as_ref()));
    // Frames of shards merge per frame.
    for k in 0..2 {
        go(&["--frame", "1", "--turntable", "30", "--shard", &format!("{k}/2")], &p(&format!("s{k}_f#.rla")));
    }
    go(&["--rotate-y", "30"], &p("r30.exr"));
    assert_eq!(merge(&[p("s0_f1.rla"), p("s1_f1.rla")], &p("m.exr"), &[]).0, 0);
    assert_eq!(exr_channels(p("m.exr").as_ref()), exr_channels(p("r30.exr").as_ref()));
}

#[test]
fn task_flags_are_checked_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("o.png");
    let o = o.to_str().unwrap();
    let rla = dir.path().join("o.rla");
    let rla = rla.to_str().unwrap();
    for (args, needle) in [
        (vec!["--shard", "1/2", "-o", o], "give -o NAME.rla"),
        (vec!["--region", "0,0,8,8", "-o", o], "give -o NAME.rla"),
        (vec!["--shard", "2/2", "-o", rla], "--shard 2/2: needs 0 ≤ K < M"),
        (vec!["--shard", "0/17", "--spp", "16", "-o", rla], "would leave some without a sample"),
        (vec!["--region", "0,0,961,8", "-o", rla], "needs X0 < X1 ≤ 960"),
        (vec!["--frames", "0..3", "--turntable", "5", "-o", o], "put #### in the output name"),
        (vec!["--frames", "0..3", "-o", "f_#.png"], "--frames needs --turntable"),
        (vec!["--frames", "3..1", "--turntable", "5", "-o", "f_#.png"], "needs A ≤ B"),
        (vec!["--turntable", "nan", "-o", o], "--turntable"),
        (vec!["--frames", "0..2", "--turntable", "5", "--resume", "x.ckpt", "-o", "f_#.png"], "give --frame K"),
    ] {
        let mut a = vec!["render"];
        a.extend(args);
        assert_clean_error(&relight(&a), needle);
    }
    assert!(!Path::new(o).exists() && !Path::new(rla).exists());
}
