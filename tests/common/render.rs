//! Scenes, worlds and statistics shared by the rendering tests.

use super::*;
use glam::{Vec2, Vec3};
use relight::image::Image;
use relight::integrator::{Appearance, World};
use relight::integrator::{Background, Strategy};
use relight::light::{EnvLight, EnvLightOptions, LightSelect};
use relight::probe::CubeMap;
use relight::render::edges::pixel_is_edge;
use relight::render::RenderOptions;
use relight::scene::demo::sphere;
use relight::scene::{Camera, Scene};

/// A unit Lambertian sphere of albedo `albedo` at the origin (32 × 16 segments).
pub fn lambert_sphere(albedo: f32) -> Scene {
    let mut scene = Scene::default();
    scene.materials.push(lambert(albedo));
    sphere(Vec3::ZERO, 1.0, 32, 16).add_to(&mut scene, 0);
    scene
}

/// Mean of the image and its standard error over `k` independent renders (seeds 0..k).
pub fn mean_se(k: u64, mut f: impl FnMut(u64) -> Image) -> (f64, f64) {
    seeds_mean_se(k, |s| mean(&f(s)))
}

pub const ALL: [Strategy; 7] = [
    Strategy::Mis,
    Strategy::MisComp,
    Strategy::MisNormal,
    Strategy::Env,
    Strategy::Bsdf,
    Strategy::Cosine,
    Strategy::Uniform,
];

/// The environment light that strategy `s` renders with (as `relight render` builds it).
pub fn env_opts(s: Strategy) -> EnvLightOptions {
    s.env_light_options()
}

/// A 6×16² cube of radiance `ls` over the upper hemisphere and black below.
pub fn upper_sky(ls: f32) -> CubeMap {
    let c0 = CubeMap::constant(16, Vec3::ZERO);
    CubeMap::from_fn(16, |f, x, y| if c0.texel_dir(f, x, y).y > 0.0 { Vec3::splat(ls) } else { Vec3::ZERO })
}

/// `opts` with `split` paths per camera sample.
pub fn split_opts(w: usize, h: usize, spp: u32, seed: u64, s: Strategy, max_depth: u32, split: u32) -> RenderOptions {
    let mut o = opts(w, h, spp, seed, s, max_depth);
    o.settings.split = split;
    o
}

/// The Lambertian sphere (albedo 0.8) under a sky over the upper hemisphere (radiance 1),
/// against a black background, for strategy `s`, and a camera 3 m away that frames it.
pub fn sky_sphere(s: Strategy) -> (World, Camera) {
    let env = EnvLight::new(&upper_sky(1.0), env_opts(s));
    let world = World::build(lambert_sphere(0.8), env, LightSelect::Power, Background::Color(Vec3::ZERO));
    (world, Camera::look_at("c", Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO, 0.8))
}

/// The demo scene under its shipped probe (resampled to a 64² cube), and its camera.
pub fn demo_world() -> (World, Camera) {
    let path = std::path::Path::new("demo.glb");
    let scene =
        relight::scene::gltf_import::import_gltf_bytes(relight::scene::demo::DEMO_GLB, path, &Default::default())
            .unwrap();
    let limits = relight::image::Limits::default();
    let (img, info) = relight::image::io::decode_image(relight::scene::demo::DEMO_PROBE_HDR, path, &limits).unwrap();
    let probe = relight::probe::load::probe_from_image(path, img, info, relight::probe::InputMapping::Latlong).unwrap();
    let env = EnvLight::new(&probe.to_cube(Some(64), 0.0), EnvLightOptions::new());
    let cam = scene.cameras[0].clone();
    (World::build(scene, env, LightSelect::Power, Background::Probe), cam)
}

/// Pixel `i`'s mean over `imgs` (its channels summed) and its sample variance.
pub fn pixel_mean_var(imgs: &[Image], i: usize) -> (f64, f64) {
    let v: Vec<f64> = imgs.iter().map(|m| m.pixels[i].element_sum() as f64).collect();
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    (mean, v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64)
}

/// What a ray through every pixel corner of a `w × h` image sees, `(w + 1) × (h + 1)`, rows
/// first.
pub fn every_corner(world: &World, cam: &Camera, w: usize, h: usize) -> Vec<Vec<Appearance>> {
    let rays = cam.rays(w as f32 / h as f32);
    let corner = |x: usize, y: usize| {
        let (o, d) = rays.ray(Vec2::new(x as f32 / w as f32, y as f32 / h as f32));
        world.appearance(o, d)
    };
    (0..=h).map(|y| (0..=w).map(|x| corner(x, y)).collect()).collect()
}

/// Whether each pixel of a `w × h` image is an edge pixel by the rule of `EdgeMask::find`,
/// with a ray through every pixel corner (the mask traces a quarter of them where the image is
/// smooth).
pub fn edge_pixels_traced_at_every_corner(world: &World, cam: &Camera, w: usize, h: usize) -> Vec<bool> {
    let c = every_corner(world, cam, w, h);
    let mut edge = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let q = [c[y][x], c[y][x + 1], c[y + 1][x], c[y + 1][x + 1]];
            edge.push(pixel_is_edge(&q));
        }
    }
    edge
}

/// A glTF with one mesh (a unit quad made of two triangles) in a data: URI, whose positions
/// are `pos`, and the given node list (JSON).
pub fn quad_gltf(pos: &[Vec3], nodes: &str, roots: &str) -> String {
    let mut bin: Vec<u8> = pos.iter().flat_map(|p| p.to_array()).flat_map(|f| f.to_le_bytes()).collect();
    let idx: [u16; 6] = [0, 1, 2, 0, 2, 3];
    bin.extend(idx.iter().flat_map(|i| i.to_le_bytes()));
    let (lo, hi) = pos.iter().fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(a, b), p| (a.min(*p), b.max(*p)));
    format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":{roots}}}],"nodes":{nodes},
        "materials":[{{"pbrMetallicRoughness":{{"baseColorFactor":[0.8,0.8,0.8,1],"metallicFactor":0,"roughnessFactor":1}},"doubleSided":true}}],
        "meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}},"indices":1,"material":0}}]}}],
        "accessors":[{{"bufferView":0,"componentType":5126,"count":4,"type":"VEC3","min":{:?},"max":{:?}}},{{"bufferView":1,"componentType":5123,"count":6,"type":"SCALAR"}}],
        "bufferViews":[{{"buffer":0,"byteOffset":0,"byteLength":48}},{{"buffer":0,"byteOffset":48,"byteLength":12}}],
        "buffers":[{{"byteLength":{},"uri":"data:application/octet-stream;base64,{}"}}]}}"#,
        lo.to_array(),
        hi.to_array(),
        bin.len(),
        base64(&bin)
    )
}
