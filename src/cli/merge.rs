//! `relight merge`.

use super::heading;
use anyhow::{bail, Result};
use relight::image::io::WriteOptions;
use relight::render::checkpoint::read_header;
use relight::render::merge::{merge, plan};
use relight::render::output::{write_output, OutputOptions};
use std::path::PathBuf;

/// Put a render's shards and tiles together into its image
///
/// Each part is an accumulation file written by `relight render --shard K/M` or `--region`
/// (-o NAME.rla). The parts' sums are added and divided by their sample count, so the image
/// is the one `relight render` gives on one machine with the same settings, bit for bit,
/// whatever the order of the parts. The parts must be of one render (same scene, probe,
/// settings and seed), with every shard of every region given once; a partial part (its task
/// was interrupted) is merged only with --allow-partial.
///
/// Examples:
///   relight merge part_*.rla -o model.exr
///   relight merge tile_*.rla -o poster.png --exposure -1
#[derive(clap::Args, Debug)]
#[command(verbatim_doc_comment)]
pub struct MergeArgs {
    /// The accumulation files (.rla), in any order.
    #[arg(value_name = "PART", required = true)]
    pub parts: Vec<PathBuf>,
    /// Output image: .png (tonemapped sRGB) or .exr, .pfm, .hdr (linear).
    #[arg(short, long, value_name = "FILE", help_heading = heading::OUTPUT)]
    pub output: PathBuf,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub display: super::DisplayArgs,
    /// Merge parts that hold fewer samples than their share, from interrupted tasks.
    ///
    /// Each region's pixels are then the mean of the samples its parts hold, and the count is
    /// reported.
    #[arg(long, help_heading = heading::OUTPUT)]
    pub allow_partial: bool,
    /// Write OpenEXR samples as half floats (half the size; 11 bits of precision).
    #[arg(long, help_heading = heading::OUTPUT)]
    pub exr_half: bool,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub limits: super::ImageLimitArgs,
}

/// Runs `relight merge`.
pub fn run(a: MergeArgs) -> Result<()> {
    a.display.check()?;
    if super::tasks::is_accumulation(&a.output) {
        bail!("{}: merge writes an image (.exr, .png, .pfm or .hdr)", a.output.display());
    }
    relight::image::io::check_output(&a.output)?;
    let inputs: Vec<&std::path::Path> = a.parts.iter().map(|p| p.as_path()).collect();
    relight::image::io::check_not_input(&a.output, &inputs)?;
    let t = std::time::Instant::now();
    let headers = a.parts.iter().map(|p| read_header(p)).collect::<relight::Result<Vec<_>>>()?;
    let plan = plan(&headers, a.allow_partial)?;
    let (w, h) = plan.size;
    let limits = a.limits.limits();
    limits.check(&a.output, w as u64, h as u64)?;
    relight::render::output::check_format(&a.output, headers[0].layout)?;
    let out = merge(&headers, &plan, &limits.budget)?;
    let opts = OutputOptions {
        write: WriteOptions { exposure: a.display.exposure, tonemap: a.display.tonemap, ..Default::default() },
        half: a.exr_half,
        metadata: super::metadata(&headers[0].key, plan.tiles.iter().map(|t| t.spp).min().unwrap_or(0), None),
    };
    write_output(&a.output, &out, &opts)?;
    let spp: Vec<u64> = plan.tiles.iter().map(|t| t.spp).collect();
    let (lo, hi) = (spp.iter().min().copied().unwrap_or(0), spp.iter().max().copied().unwrap_or(0));
    note!(
        "wrote {} ({w}×{h}, {} of {} spp, from {} part{} in {} region{}) in {:.2} s",
        a.output.display(),
        if lo == hi { lo.to_string() } else { format!("{lo} to {hi}") },
        plan.spp_total,
        headers.len(),
        if headers.len() == 1 { "" } else { "s" },
        plan.tiles.len(),
        if plan.tiles.len() == 1 { "" } else { "s" },
        t.elapsed().as_secs_f64()
    );
    if plan.partial {
        for t in plan.tiles.iter().filter(|t| t.spp < plan.spp_total as u64) {
            note!("warning: partial: region {} has {} of {} samples per pixel", t.region, t.spp, plan.spp_total);
        }
    }
    Ok(())
}
