//! What a path tells the passes besides its radiance: the first hit's surface (for the data
//! passes, [`crate::render::aov`]) and, event by event, the labels that light-path expressions
//! match ([`crate::render::lpe`]). The path loop is generic over an [`Observer`]; the plain
//! render's, [`Unobserved`], does nothing and compiles away.
//!
//! Labels: a path carries one automaton state per expression. A light sample's contribution
//! is split between the diffuse lobe (`RD`) and the others (`RG`/`RS`, `TG`/`TS` below the
//! surface) in proportion to their values, channel by channel, so the split is exact. A BSDF
//! sample continues with one label, the diffuse one with probability
//! `Y(f_diffuse) / Y(f)` (luminance) from a hash of the sampled direction, so that no random
//! number of the path's own stream is spent and the beauty is unchanged: every pass stays an
//! estimate of its share, and the passes still add up to the beauty sample by sample.

use super::path::CameraRay;
use super::shading::Surface;
use super::World;
use crate::bsdf::Bsdf;
use crate::render::lpe::{Event, Lpe};
use glam::Vec3;

/// An observer of paths.
pub(crate) trait Observer {
    /// Whether paths carry labels; when false every label method is a no-op.
    const LABELS: bool;
    /// The labels a path carries.
    type Labels: Copy;
    /// The camera ray hit `sf`.
    #[inline(always)]
    fn first_hit(&mut self, _world: &World, _sf: &Surface, _ray: &CameraRay) {}
    /// The labels of a path that has just left the camera.
    fn eye(&self) -> Self::Labels;
    /// The labels after scattering event `e`.
    fn scatter(&self, s: &Self::Labels, e: Event) -> Self::Labels;
    /// A path whose events from the eye gave `s` reached light `light`, carrying `c`.
    fn add(&mut self, s: &Self::Labels, light: Event, c: Vec3);
    /// Scale of the contributions that follow (split paths are averaged).
    fn set_scale(&mut self, k: f32);
    /// A light sample's contribution `c` at a vertex whose labels are `s`: `cd` of it through
    /// the diffuse lobe (`RD`), the rest through the others (`other`), then `light`.
    #[inline]
    fn add_split(&mut self, s: &Self::Labels, light: Event, c: Vec3, cd: Vec3, other: Event) {
        if cd != Vec3::ZERO {
            self.add(&self.scatter(s, Event::RD), light, cd);
        }
        self.add(&self.scatter(s, other), light, c - cd);
    }
}

/// The plain render: nothing observed.
pub(crate) struct Unobserved;

impl Observer for Unobserved {
    const LABELS: bool = false;
    type Labels = ();
    #[inline(always)]
    fn eye(&self) {}
    #[inline(always)]
    fn scatter(&self, _: &(), _: Event) {}
    #[inline(always)]
    fn add(&mut self, _: &(), _: Event, _: Vec3) {}
    #[inline(always)]
    fn set_scale(&mut self, _: f32) {}
}

/// Most light-path passes a render takes.
pub const MAX_LIGHT_PASSES: usize = 16;

/// The light-path passes' sums of one camera sample.
pub(crate) struct LightPasses<'a> {
    lpes: &'a [Lpe],
    /// The sum of each expression's contributions.
    pub sums: [Vec3; MAX_LIGHT_PASSES],
    scale: f32,
    /// The labels of a path leaving the camera.
    eye: [u8; MAX_LIGHT_PASSES],
}

impl<'a> LightPasses<'a> {
    /// Sums for `lpes` (at most [`MAX_LIGHT_PASSES`]), all zero; `eye` their labels of a
    /// path leaving the camera ([`Self::eye_of`]).
    pub fn new(lpes: &'a [Lpe], eye: [u8; MAX_LIGHT_PASSES]) -> LightPasses<'a> {
        let lpes = &lpes[..lpes.len().min(MAX_LIGHT_PASSES)];
        LightPasses { lpes, sums: [Vec3::ZERO; MAX_LIGHT_PASSES], scale: 1.0, eye }
    }

    /// The labels of a path leaving the camera, for `lpes`: computed once per pass, not per
    /// sample.
    pub fn eye_of(lpes: &[Lpe]) -> [u8; MAX_LIGHT_PASSES] {
        let mut eye = [0u8; MAX_LIGHT_PASSES];
        for (q, l) in eye.iter_mut().zip(lpes) {
            *q = l.step(l.start(), Event::E);
        }
        eye
    }

    /// The labels after `e`.
    #[inline]
    pub fn step(&self, s: &[u8; MAX_LIGHT_PASSES], e: Event) -> [u8; MAX_LIGHT_PASSES] {
        let mut out = *s;
        for (o, l) in out.iter_mut().zip(self.lpes) {
            *o = l.step(*o, e);
        }
        out
    }

    /// Adds `c` to every pass whose expression accepts the labels `s` followed by `light`.
    #[inline]
    pub fn add(&mut self, s: &[u8; MAX_LIGHT_PASSES], light: Event, c: Vec3) {
        let c = c * self.scale;
        for ((sum, l), &q) in self.sums.iter_mut().zip(self.lpes).zip(s) {
            if l.accepts_after(q, light) {
                *sum += c;
            }
        }
    }

    /// The labels of a path leaving the camera.
    #[inline]
    pub fn eye(&self) -> [u8; MAX_LIGHT_PASSES] {
        self.eye
    }

    pub fn set_scale(&mut self, k: f32) {
        self.scale = k;
    }

    /// [`Observer::add_split`], one lookup per pass and part.
    #[inline]
    pub fn add_split(&mut self, s: &[u8; MAX_LIGHT_PASSES], light: Event, c: Vec3, cd: Vec3, other: Event) {
        let (cd, co) = (cd * self.scale, (c - cd) * self.scale);
        for ((sum, l), &q) in self.sums.iter_mut().zip(self.lpes).zip(s) {
            if l.accepts_after_two(q, Event::RD, light) {
                *sum += cd;
            }
            if l.accepts_after_two(q, other, light) {
                *sum += co;
            }
        }
    }
}

/// The event of `bsdf`'s lobes other than the diffuse one, for `wi` below (`below`) or above
/// the surface.
#[inline]
pub(crate) fn other_lobes(bsdf: &Bsdf, below: bool) -> Event {
    match (below, bsdf.is_sharp()) {
        (false, false) => Event::RG,
        (false, true) => Event::RS,
        (true, false) => Event::TG,
        (true, true) => Event::TS,
    }
}

/// Adds a contribution `c` through `bsdf` at a vertex whose labels are `s`, from `light` along
/// `wi_l` (seen from `wo_l`), split between the diffuse lobe and the others in proportion to
/// their values `f_d` and `f - f_d`, channel by channel.
#[inline]
pub(crate) fn add_split<O: Observer>(obs: &mut O, s: &O::Labels, light: Event, c: Vec3, lobes: Lobes) {
    let cd = c * diffuse_share(lobes.diffuse, lobes.f);
    obs.add_split(s, light, c, cd, lobes.other);
}

/// The share, channel by channel, that a BSDF's diffuse part `fd` has of its value `f` (0
/// where `f` is).
#[inline]
pub(crate) fn diffuse_share(fd: Vec3, f: Vec3) -> Vec3 {
    let share = |d: f32, f: f32| if f > 0.0 { (d / f).clamp(0.0, 1.0) } else { 0.0 };
    Vec3::new(share(fd.x, f.x), share(fd.y, f.y), share(fd.z, f.z))
}

/// A BSDF value split by lobe for the labels.
#[derive(Clone, Copy)]
pub(crate) struct Lobes {
    /// The whole value.
    pub f: Vec3,
    /// The diffuse lobe's part.
    pub diffuse: Vec3,
    /// The other lobes' event.
    pub other: Event,
}

impl Lobes {
    /// Nothing.
    pub const ZERO: Lobes = Lobes { f: Vec3::ZERO, diffuse: Vec3::ZERO, other: Event::RG };

    /// `bsdf`'s value `f` at (`wo_l`, `wi_l`), split.
    #[inline]
    pub fn of(bsdf: &Bsdf, wo_l: Vec3, wi_l: Vec3, f: Vec3) -> Lobes {
        Lobes { f, diffuse: bsdf.diffuse_part(wo_l, wi_l), other: other_lobes(bsdf, wi_l.z < 0.0) }
    }

    /// The label a BSDF sample in direction `wi_l` continues with: the diffuse one with
    /// probability `Y(f_d) / Y(f)`, from a hash of the direction and `depth`.
    #[inline]
    pub fn sampled(&self, wi_l: Vec3, depth: u32) -> Event {
        let y = |v: Vec3| 0.2126 * v.x + 0.7152 * v.y + 0.0722 * v.z;
        let p = if y(self.f) > 0.0 { y(self.diffuse) / y(self.f) } else { 0.0 };
        if p <= 0.0 {
            return self.other;
        }
        let h = crate::sampling::rng::mix64(
            ((wi_l.x.to_bits() as u64) << 32)
                ^ ((wi_l.y.to_bits() as u64) << 7)
                ^ wi_l.z.to_bits() as u64
                ^ depth as u64,
        );
        let u = (h >> 40) as f32 / (1u64 << 24) as f32;
        if u < p {
            Event::RD
        } else {
            self.other
        }
    }
}
