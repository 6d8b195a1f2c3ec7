//! `relight compare`.

use super::heading;
use super::render::parse_size;
use anyhow::{bail, Context, Result};
use relight::compare::report::{convergence_plots, grid_png, markdown, Report};
use relight::compare::{report_strategy, run_strategy, Budget, REL_MSE_EPS};
use relight::image::io::{read_image, write_image, WriteOptions};
use relight::image::{Image, Limits};
use relight::integrator::{Background, Settings, Strategy, World};
use relight::light::{EnvLight, EnvLightOptions, LightSelect};
use relight::render::{render, RenderOptions};
use std::path::PathBuf;
use std::sync::Arc;

/// Compare sampling strategies: noise, error, time and convergence against a reference
///
/// Example: relight compare model.glb --probe place.hdr --spp 16 -o compare_model
///
/// Each strategy (`relight render --strategy` values, all unbiased estimators of the same image)
/// is rendered with the same budget, then compared with a reference: RMSE, relative MSE, mean
/// absolute error, the mean image value's bias with its standard error, time, samples per
/// second, efficiency 1/(relMSE · time), a per-pixel variance estimate from two independent
/// half-sample images (no reference needed), and the convergence of relMSE with spp (1, 2, 4,
/// …) with its fitted log-log slope (≈ -1 when unbiased). Writes, in DIR: one EXR per strategy,
/// reference.exr (reused on a rerun with the same settings), grid.png (every strategy beside
/// the reference at one exposure, a false-colour relative-error map under each),
/// convergence.png and .svg, report.json and report.md.
#[derive(clap::Args, Debug)]
#[command(verbatim_doc_comment)]
pub struct CompareArgs {
    #[command(flatten)]
    #[allow(missing_docs)]
    pub input: super::SceneArgs,
    /// Samples per pixel per strategy (equal sample count).
    #[arg(allow_negative_numbers = true, long, default_value_t = 32, value_name = "N", help_heading = heading::OUTPUT)]
    pub spp: u32,
    /// Give every strategy this many seconds instead of equal spp.
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true, help_heading = heading::OUTPUT)]
    pub equal_time: Option<f64>,
    /// A reference image (linear EXR of the same size) [default: render one with mis].
    #[arg(long, value_name = "FILE.exr", conflicts_with = "reference_spp", help_heading = heading::OUTPUT)]
    pub reference: Option<PathBuf>,
    /// Samples per pixel of the rendered reference [default: 16 × --spp].
    #[arg(allow_negative_numbers = true, long, value_name = "M", help_heading = heading::OUTPUT)]
    pub reference_spp: Option<u32>,
    /// Image size WxH in pixels.
    #[arg(long, default_value = "256x256", value_name = "WxH", help_heading = heading::OUTPUT)]
    pub size: String,
    /// Output folder (created if missing).
    #[arg(short, long, value_name = "DIR", default_value = "compare", help_heading = heading::OUTPUT)]
    pub output: PathBuf,
    /// Random seed.
    #[arg(allow_negative_numbers = true, long, default_value_t = 0, value_name = "N", help_heading = heading::OUTPUT)]
    pub seed: u64,
    /// Worker threads [default: all cores].
    ///
    /// Equal-sample figures do not depend on it; times and efficiencies do.
    #[arg(allow_negative_numbers = true, long, value_name = "N", help_heading = heading::OUTPUT)]
    pub threads: Option<usize>,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub display: super::DisplayArgs,
    /// No progress bar.
    #[arg(long, help_heading = heading::OUTPUT)]
    pub quiet: bool,
    /// Strategies to compare, comma separated (any of `relight render --strategy`).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "uniform,cosine,bsdf,env,mis,mis-normal", help_heading = heading::ADVANCED)]
    pub strategies: Vec<Strategy>,
    /// Maximum number of path segments, as in `relight render`.
    #[arg(allow_negative_numbers = true, long, default_value_t = 16, value_name = "N", help_heading = heading::ADVANCED)]
    pub max_depth: u32,
    /// Random numbers: independent (random) or Owen-scrambled Sobol.
    ///
    /// Independent random numbers by default, so that the fitted slopes measure each
    /// strategy's Monte Carlo rate (-1); Owen-scrambled Sobol converges faster than -1 on
    /// smooth integrands.
    #[arg(long, value_enum, default_value_t = relight::sampling::sobol::SamplerKind::Random, help_heading = heading::ADVANCED)]
    pub sampler: relight::sampling::sobol::SamplerKind,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub limits: super::ImageLimitArgs,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub scene_limits: super::SceneLimitArgs,
}

/// Runs `relight compare`.
pub fn run(a: CompareArgs) -> Result<()> {
    let pool = super::thread_pool(a.threads)?;
    pool.install(|| run_in_pool(a))
}

fn run_in_pool(a: CompareArgs) -> Result<()> {
    let (w, h) = check(&a)?;
    let limits = a.limits.limits();
    let (scene, cube) = a.input.load(&limits, &a.scene_limits)?;
    let cam = a.input.camera(&scene, w as f32 / h as f32)?;
    // Check a given reference before any rendering.
    let given_ref = given_reference(&a, w, h, &limits)?;
    let cube = Arc::new(cube);
    let env_for = |s: Strategy| {
        EnvLight::from_shared(
            cube.clone(),
            EnvLightOptions {
                rotate_y_deg: a.input.rotate_y,
                intensity: a.input.probe_intensity,
                ..s.env_light_options()
            },
        )
    };
    let world = World::build(scene.clone(), env_for(Strategy::Mis), LightSelect::Power, Background::Probe);
    let world_for = |s: Strategy| {
        a.strategies
            .contains(&s)
            .then(|| World::build(scene.clone(), env_for(s), LightSelect::Power, Background::Probe))
    };
    let (world_comp, world_normal) = (world_for(Strategy::MisComp), world_for(Strategy::MisNormal));
    let base = RenderOptions {
        width: w,
        height: h,
        spp: a.spp,
        spp_per_pass: a.spp,
        time_limit: None,
        seed: a.seed,
        settings: Settings { strategy: Strategy::Mis, max_depth: a.max_depth.max(1), ..Settings::default() },
        sampler: a.sampler,
        progress: false,
    };
    let ref_spp = a.reference_spp.unwrap_or(16 * a.spp).max(1);
    let budget = match a.equal_time {
        Some(t) => Budget::Time(t),
        None => Budget::Spp(a.spp),
    };
    let total = a.strategies.len() as u64 * a.spp as u64 + if given_ref.is_none() { ref_spp as u64 } else { 0 };
    let bar = if a.quiet { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new(total) };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} spp {msg} eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );

    // The reference: given, cached, or rendered with mis (seed offset so it is independent).
    let ref_path = a.output.join("reference.exr");
    let key = serde_json::json!({
        "scene": a.input.scene.as_ref().map(|p| p.display().to_string()), "probe": a.input.probe.as_ref().map(|p| p.display().to_string()),
        "size": [w, h], "spp": ref_spp, "seed": a.seed, "max_depth": a.max_depth, "rotate_y": a.input.rotate_y,
        "intensity": a.input.probe_intensity, "camera": [&a.input.camera, &a.input.eye, &a.input.target], "fov": a.input.fov,
    });
    let key_path = a.output.join("reference.json");
    let (reference, ref_source) = match given_ref {
        Some(img) => {
            (img, format!("given: {}", a.reference.as_ref().map(|p| p.display().to_string()).unwrap_or_default()))
        }
        None => {
            let cached =
                std::fs::read(&key_path).ok().and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok());
            match (cached == Some(key.clone()), ref_path.exists()) {
                (true, true) => {
                    bar.inc(ref_spp as u64);
                    (read_image(&ref_path, &limits)?.0, format!("cached mis render, {ref_spp} spp"))
                }
                _ => {
                    bar.set_message("reference (mis)");
                    let o = RenderOptions {
                        spp: ref_spp,
                        spp_per_pass: ref_spp.min(16),
                        seed: a.seed ^ 0x005e_ed0f_5eed,
                        ..base.clone()
                    };
                    let r = render(&world, &cam, &o);
                    bar.inc(ref_spp as u64);
                    write_image(&ref_path, &r.image, &WriteOptions::default())?;
                    relight::image::atomic::write_bytes_atomic(
                        &key_path,
                        serde_json::to_string_pretty(&key)?.as_bytes(),
                    )?;
                    (r.image, format!("mis render, {ref_spp} spp"))
                }
            }
        }
    };
    let mut reports = Vec::new();
    let mut images = Vec::new();
    for &s in &a.strategies {
        bar.set_message(s.name().to_string());
        let wld = match s {
            Strategy::MisComp => world_comp.as_ref().unwrap_or(&world),
            Strategy::MisNormal => world_normal.as_ref().unwrap_or(&world),
            _ => &world,
        };
        let tick = |k: u64| bar.inc(k);
        let run = run_strategy(wld, &cam, &base, s, budget, &tick);
        let file = format!("{}.exr", s.name());
        write_image(&a.output.join(&file), &run.image, &WriteOptions::default())?;
        let rep = report_strategy(s, &run, &reference, &file);
        images.push((s.name().to_string(), run.image));
        reports.push(rep);
    }
    bar.finish_and_clear();
    let refs: Vec<(String, &relight::image::Image, f64)> =
        images.iter().zip(&reports).map(|((n, i), r)| (n.clone(), i, r.errors.rel_mse)).collect();
    grid_png(&a.output.join("grid.png"), &reference, &refs, a.display.exposure, a.display.tonemap)?;
    convergence_plots(&a.output.join("convergence.png"), &a.output.join("convergence.svg"), &reports)?;
    let report = Report {
        scene: a.input.scene.as_ref().map_or("<built-in demo scene>".into(), |p| p.display().to_string()),
        probe: a.input.probe.as_ref().map_or("<built-in city probe>".into(), |p| p.display().to_string()),
        width: w,
        height: h,
        budget: if a.equal_time.is_some() { "time".into() } else { "spp".into() },
        budget_value: a.equal_time.unwrap_or(a.spp as f64),
        reference: match &a.reference {
            Some(p) => p.display().to_string(),
            None => "reference.exr".to_string(),
        },
        reference_source: ref_source,
        rel_mse_eps: REL_MSE_EPS,
        strategies: reports,
    };
    relight::image::atomic::write_bytes_atomic(
        &a.output.join("report.json"),
        serde_json::to_string_pretty(&report)?.as_bytes(),
    )?;
    markdown(&a.output.join("report.md"), &report)?;
    print_table(&report)?;
    note!(
        "wrote {} (report.md, report.json, grid.png, convergence.png/.svg, one EXR per strategy)",
        a.output.display()
    );
    Ok(())
}

/// Checks the flags and the output folder before any work; returns the image size.
fn check(a: &CompareArgs) -> Result<(usize, usize)> {
    let (w, h) = parse_size(&a.size)?;
    a.input.check()?;
    a.display.check()?;
    if a.spp < 2 {
        bail!("--spp must be at least 2 (each strategy is rendered as two halves)");
    }
    if a.strategies.is_empty() {
        bail!("--strategies: give at least one");
    }
    if let Some(t) = a.equal_time {
        if !(t > 0.0 && t.is_finite()) {
            bail!("--equal-time must be a positive number of seconds");
        }
    }
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("{}: cannot create the output folder", a.output.display()))?;
    relight::image::io::check_output(&a.output.join("grid.png"))
        .with_context(|| format!("{}: cannot write in the output folder", a.output.display()))?;
    Ok((w, h))
}

/// The image given with `--reference`, checked: its size must be the comparison's and its
/// pixels finite.
fn given_reference(a: &CompareArgs, w: usize, h: usize, limits: &Limits) -> Result<Option<Image>> {
    let Some(p) = &a.reference else { return Ok(None) };
    let (img, _) = read_image(p, limits)?;
    if (img.width, img.height) != (w, h) {
        bail!(
            "{}: the reference is {}×{}, the comparison renders {w}×{h} (--size)",
            p.display(),
            img.width,
            img.height
        );
    }
    if img.pixels.iter().any(|p| !p.is_finite()) {
        bail!("{}: the reference has NaN or infinite pixels", p.display());
    }
    Ok(Some(img))
}

/// Prints the report's table on standard output.
fn print_table(report: &Report) -> Result<()> {
    outln!(
        "{:<10} {:>6} {:>8} {:>11} {:>11} {:>12} {:>7}",
        "strategy",
        "spp",
        "time s",
        "relMSE",
        "RMSE",
        "efficiency",
        "slope"
    )?;
    for r in &report.strategies {
        outln!(
            "{:<10} {:>6} {:>8.2} {:>11.3e} {:>11.3e} {:>12.3e} {:>7.2}",
            r.strategy,
            r.spp,
            r.time_s,
            r.errors.rel_mse,
            r.errors.rmse,
            r.efficiency,
            r.slope
        )?;
    }
    Ok(())
}
