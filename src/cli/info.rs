//! `relight info`.

use super::warn_sanitized;
use anyhow::Result;
use relight::probe::stats::probe_info;
use relight::probe::{read_probe_source, InputMapping};
use std::path::PathBuf;

/// Print facts about a light probe: size, mapping, range, power, brightest direction.
///
/// Resolution, mapping, channels and compression; min/max/mean of the stored values over the
/// map's own domain (the disk of an angular map or mirror ball, the faces of a cross); counts
/// of NaN, infinite and negative values (replaced by 0); dynamic range between the 1st and
/// 99.999th percentiles of the non-black texels' luminance, weighted by solid angle; total
/// power ∫L dω and upward irradiance ∫L cos⁺θ dω per channel; the brightest direction
/// (azimuth 0° = -Z, 90° = +X; elevation above the horizon) and the fraction of power in the
/// brightest 1% of the sphere.
#[derive(clap::Args, Debug)]
pub struct InfoArgs {
    /// The probe file (.exr, .pfm, .hdr, .png, .jpg).
    pub probe: PathBuf,
    /// Input mapping (see `relight convert --help`).
    #[arg(long, value_enum, default_value_t = InputMapping::Auto)]
    pub from: InputMapping,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub limits: super::ImageLimitArgs,
}

fn rgb(v: [f64; 3]) -> String {
    format!("{:.6} {:.6} {:.6}", v[0], v[1], v[2])
}

/// Runs `relight info`.
pub fn run(a: InfoArgs) -> Result<()> {
    let src = read_probe_source(&a.probe, a.from, &a.limits.limits())?;
    let i = probe_info(&src);
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&i)?)?;
        return Ok(());
    }
    warn_sanitized(&src.path, src.raw.bad);
    outln!("file            {}", i.file)?;
    outln!("format          {:?}, {}×{}, {}, compression {}", i.format, i.width, i.height, i.channels, i.compression)?;
    outln!("mapping         {}", i.mapping.name())?;
    outln!("min (r g b)     {}", rgb(i.min))?;
    outln!("max (r g b)     {}", rgb(i.max))?;
    outln!("mean (r g b)    {}", rgb(i.mean))?;
    outln!("bad values      {} NaN, {} Inf, {} negative", i.nan_count, i.inf_count, i.negative_count)?;
    outln!(
        "dynamic range   {:.1} stops (luminance {:.4} to {:.4}: the 1st and 99.999th percentiles of the non-black texels by solid angle)",
        i.dynamic_range_stops,
        i.luminance_low,
        i.luminance_high
    )?;
    outln!("power ∫L dω     {}", rgb(i.power))?;
    outln!("irradiance up   {}", rgb(i.irradiance_up))?;
    let d = i.brightest_direction;
    outln!(
        "brightest       ({:.4}, {:.4}, {:.4}), azimuth {:.1}°, elevation {:.1}°",
        d[0],
        d[1],
        d[2],
        i.brightest_azimuth_deg,
        i.brightest_elevation_deg
    )?;
    outln!("sun fraction    {:.3} of the power in the brightest 1% of the sphere", i.sun_fraction)?;
    Ok(())
}
