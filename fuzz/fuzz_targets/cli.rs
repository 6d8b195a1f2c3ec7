//! Command-line fuzzing: the input is read as a recipe for a `render`, `convert` or `tonemap`
//! command line (flags from the verbs' own lists, values from a table of hostile numbers and
//! names or raw bytes), which is parsed and checked as the binary does before it reads a file
//! (`cli::check_flags`). Nothing is loaded, rendered or written; every path is a bare name in
//! a scratch folder, so the output checks touch nothing else.
#![no_main]
use libfuzzer_sys::fuzz_target;

#[path = "../../src/cli/mod.rs"]
#[allow(dead_code, unused_imports, unused_macros, missing_docs)]
mod cli;

const RENDER: &[&str] = &[
    "--size",
    "--spp",
    "--time-limit",
    "--seed",
    "--threads",
    "--exposure",
    "--tonemap",
    "--background",
    "--eye",
    "--target",
    "--fov",
    "--rotate-y",
    "--probe-intensity",
    "--max-depth",
    "--split",
    "--fork",
    "--photons",
    "--pass-spp",
    "--max-pixels",
    "--max-memory",
    "--max-triangles",
    "--camera",
    "--strategy",
    "--light-select",
    "--sampler",
    "-o",
    "--probe",
    "--probe-mapping",
    "--resume",
    "--uniform-split",
    "--quiet",
    "--auto-exposure",
];
const CONVERT: &[&str] =
    &["--to", "--from", "--size", "--rotate-y", "--exposure", "--tonemap", "-o", "--max-pixels", "--max-memory"];
const TONEMAP: &[&str] = &["--exposure", "--tonemap", "--auto-exposure", "-o"];
const VALUES: &[&str] = &[
    "NaN",
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "-0",
    "1",
    "2",
    "64",
    "65",
    "1e300",
    "-1e300",
    "1e-300",
    "1e308",
    "4294967295",
    "4294967296",
    "18446744073709551615",
    "18446744073709551616",
    "9223372036854775807",
    "1x1",
    "0x0",
    "8x8",
    "65536x65536",
    "18446744073709551615x2",
    "4x-1",
    "x",
    "1,2,3",
    "0,0,0",
    "1,2",
    "nan,0,0",
    "1e39,0,0",
    "a.png",
    "a.exr",
    "a.hdr",
    "a.pfm",
    "a.jpg",
    "a",
    "",
    ".",
    "..",
    "a.png.ckpt",
    "probe",
    "black",
    "cross",
    "vcross",
    "latlong",
    "angular",
    "sphere",
    "faces",
    "strip",
    "auto",
    "none",
    "aces",
    "khronos-neutral",
    "mis",
    "mis-normal",
    "uniform",
    "power",
    "sobol",
    "random",
];

#[path = "recipe.rs"]
mod recipe;
use recipe::Recipe;

/// A value from the table, or a short raw string.
fn value(r: &mut Recipe) -> String {
    let b = r.byte() as usize;
    if b < 200 {
        return VALUES[b % VALUES.len()].to_string();
    }
    let n = (r.byte() % 24) as usize;
    let raw: Vec<u8> = (0..n).map(|_| r.byte()).collect();
    String::from_utf8_lossy(&raw).into_owned()
}

fn command_line(r: &mut Recipe) -> Vec<String> {
    let (verb, flags) = match r.byte() % 3 {
        0 => ("render", RENDER),
        1 => ("convert", CONVERT),
        _ => ("tonemap", TONEMAP),
    };
    let mut args = vec![verb.to_string()];
    if verb != "render" || r.byte() % 2 == 0 {
        args.push(value(r));
    }
    for _ in 0..r.byte() % 12 {
        let f = r.byte() as usize;
        args.push(flags[f % flags.len()].to_string());
        if f < 224 {
            args.push(value(r));
        }
    }
    args
}

fuzz_target!(|data: &[u8]| {
    static SCRATCH: std::sync::Once = std::sync::Once::new();
    SCRATCH.call_once(|| {
        let d = std::env::temp_dir().join("relight-fuzz-cli");
        let _ = std::fs::create_dir_all(&d);
        let _ = std::env::set_current_dir(&d);
    });
    let args = command_line(&mut Recipe(data));
    // Bare names only: no path may leave the scratch folder.
    if args.iter().any(|a| a.contains('/') || a.contains('\0')) {
        return;
    }
    let _ = cli::check_flags(&args);
});
