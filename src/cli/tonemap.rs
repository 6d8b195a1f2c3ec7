//! `relight tonemap`.

use super::heading;
use anyhow::{bail, Result};
use relight::image::io::{read_image, write_image, WriteOptions};
use relight::image::tonemap::auto_exposure;
use std::path::PathBuf;

/// Turn a linear image (a render's EXR, PFM or HDR) into a viewable PNG
///
/// The same exposure and tonemaps as `relight render`, so a render saved as EXR can be
/// looked at with another exposure or curve without rendering it again.
///
/// Examples:
///   relight tonemap model.exr -o model.png
///   relight tonemap model.exr --exposure -1.5 --tonemap agx -o model_agx.png
///   relight tonemap probe.hdr --auto-exposure -o probe.png
#[derive(clap::Args, Debug)]
#[command(verbatim_doc_comment)]
pub struct TonemapArgs {
    /// The linear image (.exr, .pfm or .hdr; .png and .jpg are decoded from sRGB).
    #[arg(value_name = "IN")]
    pub input: PathBuf,
    /// The PNG to write.
    #[arg(short, long, value_name = "OUT.png", help_heading = heading::OUTPUT)]
    pub output: PathBuf,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub display: super::DisplayArgs,
    /// Choose the exposure that brings the log-average luminance to middle grey (0.18).
    ///
    /// Pixels that are black do not count. --exposure is added on top, so `--auto-exposure
    /// --exposure 1` is one stop brighter than the automatic choice.
    #[arg(long, help_heading = heading::OUTPUT)]
    pub auto_exposure: bool,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub limits: super::ImageLimitArgs,
}

/// Runs `relight tonemap`.
pub fn run(a: TonemapArgs) -> Result<()> {
    a.display.check()?;
    let is_png = a.output.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if !is_png {
        bail!("{}: relight tonemap writes PNG; for a linear format use `relight convert`", a.output.display());
    }
    relight::image::io::check_output(&a.output)?;
    relight::image::io::check_not_input(&a.output, &[&a.input])?;
    let (mut img, _) = read_image(&a.input, &a.limits.limits())?;
    super::warn_sanitized(&a.input, img.sanitize());
    let auto = if a.auto_exposure { auto_exposure(&img.pixels) } else { 0.0 };
    let exposure = auto + a.display.exposure;
    write_image(&a.output, &img, &WriteOptions { exposure, tonemap: a.display.tonemap, ..Default::default() })?;
    note!(
        "wrote {} ({}×{}, exposure {exposure:+.2} EV{}, {} tonemap)",
        a.output.display(),
        img.width,
        img.height,
        if a.auto_exposure { " chosen automatically" } else { "" },
        clap::ValueEnum::to_possible_value(&a.display.tonemap).map_or("?".into(), |v| v.get_name().to_string())
    );
    Ok(())
}
