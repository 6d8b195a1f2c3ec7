//! Writes a synthetic bracket with its known answer, for `benches/assemble_opencv.py`:
//!
//!   cargo run --release --example brackets -- OUT_DIR PROBE EV FRAMES SEED
//!
//! OUT_DIR gets `frame0.png`… (8-bit, through the film S-curve of `capture::synthetic`, with
//! 1% sensor noise and half a code of read noise), `times.txt` (seconds, one a line),
//! `truth.pfm` (the probe at half size: the radiance the frames saw) and `truth_g.txt` (the
//! curve's ln f⁻¹ at codes 0–255; ±inf at the ends).

use relight::capture::synthetic::{bracket, film, film_g, half};
use relight::image::io::{read_image, write_image, WriteOptions};
use relight::image::Limits;
use std::path::PathBuf;

fn main() -> anyhow::Result<()> {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let [out, probe, ev, frames, seed] = &a[..] else {
        anyhow::bail!("usage: brackets OUT_DIR PROBE EV FRAMES SEED");
    };
    let (ev, n, seed): (i32, i32, u64) = (ev.parse()?, frames.parse()?, seed.parse()?);
    let out = PathBuf::from(out);
    std::fs::create_dir_all(&out)?;
    let truth = half(&read_image(probe.as_ref(), &Limits::from_env())?.0);
    let times: Vec<f64> = (0..n).map(|k| 2f64.powi(ev * (k - n / 2))).collect();
    for (k, f) in bracket(&truth, &times, seed, film).iter().enumerate() {
        let bytes: Vec<u8> = f.codes.iter().flat_map(|c| c.map(|v| v as u8)).collect();
        let path = out.join(format!("frame{k}.png"));
        image::save_buffer(&path, &bytes, f.width as u32, f.height as u32, image::ExtendedColorType::Rgb8)?;
    }
    let lines = |v: Vec<f64>| v.iter().map(|t| format!("{t}\n")).collect::<String>();
    std::fs::write(out.join("times.txt"), lines(times))?;
    std::fs::write(out.join("truth_g.txt"), lines((0..256).map(|z| film_g(z as f64)).collect()))?;
    write_image(&out.join("truth.pfm"), &truth, &WriteOptions::default())?;
    Ok(())
}
