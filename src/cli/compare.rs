//! `relight compare`.

use super::heading;
use super::render::parse_size;
use anyhow::{bail, Context, Result};
use relight::compare::report::{convergence_plots, grid_png, markdown, GridImage, Report};
use relight::compare::summary::conclude;
use relight::compare::{report_strategy, run_seed, Budget, Reference, REL_MSE_EPS};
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
/// is rendered --seeds times with independent random numbers at the same budget (equal
/// samples, and with --budget spp,time equal time as well), and each render is measured
/// against a reference. Per strategy: the relative MSE's mean, median and 95% interval over
/// the seeds, a robust relative MSE (each pixel's error winsorised at the 99.9th percentile)
/// that ranks the strategies, the share of the error in the worst 0.1% of pixels and whether
/// that makes the strategy heavy-tailed, time, efficiency 1/(relMSE · time), the image mean's
/// bias against both standard errors, and the convergence with spp and its slope. The
/// reference is render's own default estimator at --reference-spp, as two independent
/// halves, so its own error is known and the report says whether it is good enough to rank
/// the strategies. Writes, in DIR: report.md (opening with sentences that say what the
/// figures show), report.json, grid.png (renders, error maps with their fireflies marked, a
/// colour bar), convergence.png and .svg, one EXR per strategy (seed 0), and the reference
/// (reference.exr and its halves, reused on a rerun with the same settings).
#[derive(clap::Args, Debug)]
#[command(verbatim_doc_comment)]
pub struct CompareArgs {
    #[command(flatten)]
    #[allow(missing_docs)]
    pub input: super::SceneArgs,
    /// Samples per pixel per render (equal sample count).
    #[arg(allow_negative_numbers = true, long, default_value_t = 32, value_name = "N", help_heading = heading::OUTPUT)]
    pub spp: u32,
    /// Independent renders per strategy and budget (2 or more give intervals).
    #[arg(allow_negative_numbers = true, long, default_value_t = 4, value_name = "K", help_heading = heading::OUTPUT)]
    pub seeds: u32,
    /// Equal samples (spp), equal time (time), or both (spp,time).
    #[arg(long, value_name = "spp|time|spp,time", help_heading = heading::OUTPUT)]
    pub budget: Option<String>,
    /// Seconds per render at equal time [default: the time render's default strategy took at equal samples].
    ///
    /// Alone, it means --budget time.
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true, help_heading = heading::OUTPUT)]
    pub equal_time: Option<f64>,
    /// A reference image (linear EXR of the same size) [default: render one, in two halves].
    ///
    /// Its own noise is then unknown, unless --reference-b gives a second, independent
    /// render of the same image: the reference is their mean, and its noise their difference.
    #[arg(long, value_name = "FILE.exr", conflicts_with = "reference_spp", help_heading = heading::OUTPUT)]
    pub reference: Option<PathBuf>,
    /// The second, independent half of --reference.
    #[arg(long, value_name = "FILE.exr", requires = "reference", help_heading = heading::OUTPUT)]
    pub reference_b: Option<PathBuf>,
    /// Samples per pixel of the rendered reference, both halves together [default: 16 × --spp].
    #[arg(allow_negative_numbers = true, long, value_name = "M", help_heading = heading::OUTPUT)]
    pub reference_spp: Option<u32>,
    /// Image size WxH in pixels.
    #[arg(long, default_value = "256x256", value_name = "WxH", help_heading = heading::OUTPUT)]
    pub size: String,
    /// Output folder (created if missing).
    #[arg(short, long, value_name = "DIR", default_value = "compare", help_heading = heading::OUTPUT)]
    pub output: PathBuf,
    /// Random seed of the first render; the others follow from it.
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
    /// smooth integrands. The reference uses render's own defaults either way.
    #[arg(long, value_enum, default_value_t = relight::sampling::sobol::SamplerKind::Random, help_heading = heading::ADVANCED)]
    pub sampler: relight::sampling::sobol::SamplerKind,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub limits: super::ImageLimitArgs,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub scene_limits: super::SceneLimitArgs,
}

/// Most seeds per strategy.
const MAX_SEEDS: u32 = 64;

/// Runs `relight compare`.
pub fn run(a: CompareArgs) -> Result<()> {
    let pool = super::thread_pool(a.threads)?;
    pool.install(|| run_in_pool(a))
}

/// The worlds of the strategies: each environment light is built for its strategy.
struct Worlds {
    plain: World,
    comp: Option<World>,
    normal: World,
}

impl Worlds {
    fn of(&self, s: Strategy) -> &World {
        match s {
            Strategy::MisComp => self.comp.as_ref().unwrap_or(&self.plain),
            Strategy::MisNormal => &self.normal,
            _ => &self.plain,
        }
    }
}

/// What [`check`] parsed.
struct Checked {
    size: (usize, usize),
    equal_spp: bool,
    equal_time: bool,
}

fn run_in_pool(a: CompareArgs) -> Result<()> {
    let c = check(&a)?;
    let (w, h) = c.size;
    let limits = a.limits.limits();
    super::render::check_film_memory((w, h), relight::render::aov::Layout::BEAUTY, &limits)?;
    let (scene, cube) = a.input.load(&limits, &a.scene_limits)?;
    let cam = a.input.camera(&scene, w as f32 / h as f32)?;
    // Check a given reference before any rendering.
    let given = given_reference(&a, w, h, &limits)?;
    let cube = Arc::new(cube);
    let world_for = |s: Strategy| {
        let opts = EnvLightOptions {
            rotate_y_deg: a.input.rotate_y,
            intensity: a.input.probe_intensity,
            ..s.env_light_options()
        };
        World::build(scene.clone(), EnvLight::from_shared(cube.clone(), opts), LightSelect::Power, Background::Probe)
    };
    let worlds = Worlds {
        plain: world_for(Strategy::Mis),
        comp: a.strategies.contains(&Strategy::MisComp).then(|| world_for(Strategy::MisComp)),
        normal: world_for(Strategy::MisNormal),
    };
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
    let ref_spp = a.reference_spp.unwrap_or(16 * a.spp).max(2);
    let runs = (a.seeds * a.strategies.len() as u32) as u64;
    let total = runs * a.spp as u64 * (c.equal_spp as u64) + if given.is_none() { ref_spp as u64 } else { 0 };
    let bar = if a.quiet { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new(total) };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} spp {msg} eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let reference = match given {
        Some(r) => r,
        None => rendered_reference(&a, ((w, h), ref_spp), (&scene, &cube, &cam), &bar, &limits)?,
    };
    let ctx = Ctx { a: &a, worlds: &worlds, cam: &cam, base: &base, reference: &reference, bar: &bar };
    // Each budget's reports and, for the grid, each strategy's seed-0 render with its error.
    let run_all = |budget: Budget| -> Result<(Vec<_>, Vec<_>)> {
        let mut reports = Vec::new();
        let mut grid = Vec::new();
        for &s in &a.strategies {
            let (rep, img) = strategy(&ctx, s, budget)?;
            let err = relight::compare::stats::image_error(&img, &reference.image);
            grid.push((s.name().to_string(), img, rep.rel_mse, err.worst));
            reports.push(rep);
        }
        Ok((reports, grid))
    };
    let (spp_reports, spp_grid) = if c.equal_spp { run_all(Budget::Spp(a.spp))? } else { Default::default() };
    let time_budget = c.equal_time.then(|| equal_time_budget(&a, &spp_reports));
    let (time_reports, time_grid) = match time_budget {
        Some(t) => run_all(Budget::Time(t))?,
        None => Default::default(),
    };
    bar.finish_and_clear();
    // With equal time alone, the pictures and the main table are those of equal time.
    let (main, extra, grid) =
        if c.equal_spp { (spp_reports, time_reports, spp_grid) } else { (time_reports, Vec::new(), time_grid) };
    write_report(&a, (w, h), &reference, main, extra, time_budget, grid)
}

/// The reference: cached from an earlier run with the same settings, or rendered now with
/// render's default estimator (MIS with the normal-binned environment, splitting, caustic
/// photons) as two halves of `spp / 2` samples with independent seeds.
fn rendered_reference(
    a: &CompareArgs,
    ((w, h), spp): ((usize, usize), u32),
    view: (&relight::scene::Scene, &Arc<relight::probe::CubeMap>, &relight::scene::Camera),
    bar: &indicatif::ProgressBar,
    limits: &Limits,
) -> Result<Reference> {
    let (scene, cube, cam) = view;
    let paths = [a.output.join("reference_a.exr"), a.output.join("reference_b.exr")];
    let key = serde_json::json!({
        "scene": a.input.scene.as_ref().map(|p| p.display().to_string()), "probe": a.input.probe.as_ref().map(|p| p.display().to_string()),
        "size": [w, h], "spp": spp, "seed": a.seed, "max_depth": a.max_depth, "rotate_y": a.input.rotate_y,
        "intensity": a.input.probe_intensity, "camera": [&a.input.camera, &a.input.eye, &a.input.target], "fov": a.input.fov,
        "estimator": relight::integrator::ESTIMATOR_VERSION, "halves": 2,
    });
    let key_path = a.output.join("reference.json");
    let source = format!("render's default estimator, {spp} spp in two independent halves");
    let cached = std::fs::read(&key_path).ok().and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok());
    if cached == Some(key.clone()) && paths.iter().all(|p| p.exists()) {
        bar.inc(spp as u64);
        let [pa, pb] = &paths;
        let (ia, ib) = (read_image(pa, limits)?.0, read_image(pb, limits)?.0);
        return Ok(Reference::from_halves(ia, ib, format!("cached: {source}")));
    }
    bar.set_message("reference");
    let env = EnvLight::from_shared(
        cube.clone(),
        EnvLightOptions {
            rotate_y_deg: a.input.rotate_y,
            intensity: a.input.probe_intensity,
            ..Strategy::MisNormal.env_light_options()
        },
    );
    let mut world = World::build(scene.clone(), env, LightSelect::Power, Background::Probe);
    world.aim_caustics(cam, w, h, a.seed);
    let split = 4;
    let opts = |seed: u64| RenderOptions {
        width: w,
        height: h,
        spp: (spp / 2).max(1),
        spp_per_pass: 16,
        time_limit: None,
        seed,
        settings: Settings {
            strategy: Strategy::MisNormal,
            max_depth: a.max_depth.max(1),
            split,
            split_edges: true,
            fork: split,
            photons: relight::integrator::caustics::PHOTONS_PER_PIXEL,
            ..Settings::default()
        },
        sampler: relight::sampling::sobol::SamplerKind::Sobol,
        progress: false,
    };
    let halves = [a.seed ^ 0x005e_ed0f_5eed, a.seed ^ 0x0b5e_ed0f_5eed].map(|s| render(&world, cam, &opts(s)).image);
    bar.inc(spp as u64);
    for (p, img) in paths.iter().zip(&halves) {
        write_image(p, img, &WriteOptions::default())?;
    }
    let [ia, ib] = halves;
    let r = Reference::from_halves(ia, ib, source);
    write_image(&a.output.join("reference.exr"), &r.image, &WriteOptions::default())?;
    relight::image::atomic::write_bytes_atomic(&key_path, serde_json::to_string_pretty(&key)?.as_bytes())?;
    Ok(r)
}

/// The seed of render `i` of a strategy: well apart, so no two renders share a stream.
fn seed_of(a: &CompareArgs, i: u32) -> u64 {
    a.seed.wrapping_add((i as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15))
}

/// What every strategy's renders share.
struct Ctx<'a> {
    a: &'a CompareArgs,
    worlds: &'a Worlds,
    cam: &'a relight::scene::Camera,
    base: &'a RenderOptions,
    reference: &'a Reference,
    bar: &'a indicatif::ProgressBar,
}

/// Renders strategy `s` `--seeds` times with `budget`, writes seed 0's image, and returns its
/// report and that image.
fn strategy(ctx: &Ctx, s: Strategy, budget: Budget) -> Result<(relight::compare::StrategyReport, Image)> {
    let Ctx { a, worlds, cam, base, reference, bar } = *ctx;
    bar.set_message(format!("{} ({})", s.name(), budget.name()));
    let tick = |k: u64| {
        if matches!(budget, Budget::Spp(_)) {
            bar.inc(k)
        }
    };
    let runs: Vec<_> =
        (0..a.seeds).map(|i| run_seed(worlds.of(s), cam, base, s, budget, seed_of(a, i), &tick)).collect();
    let file = match budget {
        Budget::Spp(_) => format!("{}.exr", s.name()),
        Budget::Time(_) => format!("{}_equal_time.exr", s.name()),
    };
    write_image(&a.output.join(&file), &runs[0].image, &WriteOptions::default())?;
    let rep = report_strategy(s, budget, &runs, reference, &file);
    let image = runs.into_iter().next().map(|r| r.image).unwrap_or_else(|| Image::new(1, 1));
    Ok((rep, image))
}

/// The seconds per render at equal time: `--equal-time`, or what render's default strategy
/// (or else the first) took at equal samples, median over seeds.
fn equal_time_budget(a: &CompareArgs, spp: &[relight::compare::StrategyReport]) -> f64 {
    if let Some(t) = a.equal_time {
        return t;
    }
    let pick = spp.iter().find(|r| r.strategy == Strategy::MisNormal.name()).or(spp.first());
    pick.map_or(1.0, |r| r.time_s).max(1e-3)
}

/// Writes the pictures and the reports, and prints the table and the summary.
fn write_report(
    a: &CompareArgs,
    (w, h): (usize, usize),
    reference: &Reference,
    main: Vec<relight::compare::StrategyReport>,
    extra: Vec<relight::compare::StrategyReport>,
    time_budget: Option<f64>,
    grid: Vec<(String, Image, f64, Vec<usize>)>,
) -> Result<()> {
    let tiles: Vec<GridImage> = grid
        .iter()
        .map(|(n, i, r, worst)| GridImage { name: n.clone(), image: i, rel_mse: *r, worst: worst.clone() })
        .collect();
    grid_png(&a.output.join("grid.png"), &reference.image, &tiles, a.display.exposure, a.display.tonemap)?;
    convergence_plots(&a.output.join("convergence.png"), &a.output.join("convergence.svg"), &main)?;
    let conclusions = conclude(&main, &extra, reference.rel_mse(), &reference.source);
    let report = Report {
        scene: a.input.scene.as_ref().map_or("<built-in demo scene>".into(), |p| p.display().to_string()),
        probe: a.input.probe.as_ref().map_or("<built-in city probe>".into(), |p| p.display().to_string()),
        width: w,
        height: h,
        spp: a.spp,
        equal_time_s: time_budget,
        seeds: a.seeds as usize,
        reference: match &a.reference {
            Some(p) => p.display().to_string(),
            None => "reference.exr".to_string(),
        },
        reference_source: reference.source.clone(),
        rel_mse_eps: REL_MSE_EPS,
        conclusions,
        strategies: main,
        strategies_equal_time: extra,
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

/// Checks the flags and the output folder before any work.
fn check(a: &CompareArgs) -> Result<Checked> {
    let size = parse_size(&a.size)?;
    a.input.check()?;
    a.display.check()?;
    if a.spp == 0 {
        bail!("--spp must be at least 1");
    }
    if !(1..=MAX_SEEDS).contains(&a.seeds) {
        bail!("--seeds must be 1 to {MAX_SEEDS}, not {}", a.seeds);
    }
    if a.strategies.is_empty() {
        bail!("--strategies: give at least one");
    }
    if let Some(t) = a.equal_time {
        if !(t > 0.0 && t.is_finite()) {
            bail!("--equal-time must be a positive number of seconds");
        }
    }
    let (equal_spp, equal_time) = match a.budget.as_deref().map(str::trim) {
        None if a.equal_time.is_some() => (false, true),
        None | Some("spp") => (true, false),
        Some("time") => (false, true),
        Some("spp,time") | Some("time,spp") => (true, true),
        Some(b) => bail!("--budget must be spp, time or spp,time, not {b:?}"),
    };
    if equal_time && !equal_spp && a.equal_time.is_none() {
        bail!("--budget time needs --equal-time SECONDS (or --budget spp,time, which times render's default strategy)");
    }
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("{}: cannot create the output folder", a.output.display()))?;
    relight::image::io::check_output(&a.output.join("grid.png"))
        .with_context(|| format!("{}: cannot write in the output folder", a.output.display()))?;
    Ok(Checked { size, equal_spp, equal_time })
}

/// The reference given with `--reference` (and `--reference-b`), checked: its size must be the
/// comparison's and its pixels finite.
fn given_reference(a: &CompareArgs, w: usize, h: usize, limits: &Limits) -> Result<Option<Reference>> {
    let Some(p) = &a.reference else { return Ok(None) };
    let read = |p: &PathBuf| -> Result<Image> {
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
        Ok(img)
    };
    let first = read(p)?;
    Ok(Some(match &a.reference_b {
        Some(q) => {
            let src = format!("given: the mean of {} and {}", p.display(), q.display());
            Reference::from_halves(first, read(q)?, src)
        }
        None => Reference { image: first, halves: None, source: format!("given: {}", p.display()) },
    }))
}

/// Prints the report's table and its summary on standard output.
fn print_table(report: &Report) -> Result<()> {
    outln!(
        "{:<10} {:>6} {:>11} {:>23} {:>11} {:>6} {:>8} {:>11} {:>6}",
        "strategy",
        "spp",
        "relMSE",
        "95% interval",
        "robust",
        "tail",
        "time s",
        "efficiency",
        "slope"
    )?;
    for r in report.strategies.iter().chain(&report.strategies_equal_time) {
        let ci = r.rel_mse_ci95.map_or("–".to_string(), |[lo, hi]| format!("{lo:.2e}–{hi:.2e}"));
        outln!(
            "{:<10} {:>6} {:>11.3e} {:>23} {:>11.3e} {:>5.1}% {:>8.2} {:>11.3e} {:>6.2}{}",
            r.strategy,
            r.spp,
            r.rel_mse,
            ci,
            r.rel_mse_robust,
            100.0 * r.tail_share,
            r.time_s,
            r.efficiency,
            r.slope,
            if r.budget == "time" { "  (equal time)" } else { "" }
        )?;
    }
    for line in &report.conclusions.summary {
        outln!("- {line}")?;
    }
    Ok(())
}
