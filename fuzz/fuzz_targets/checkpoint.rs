//! Fuzz accumulation files (checkpoints and shards) and the merge's checks.
//!
//! Mode 0 feeds the bytes as they are (mutations of a real file mostly meet the checksum).
//! Mode 1 reads them as a recipe for a file whose fields (sizes, region, shard, sample
//! counts, sums up to `i128::MAX`) are mutated and then sealed with a valid checksum, so
//! that the field checks behind the checksum are reached, then checks it against a render
//! as `--resume` would. Mode 2 builds a set of headers and plans their merge.
#![no_main]
use libfuzzer_sys::fuzz_target;
use relight::render::checkpoint::{self, Accumulation, Header, Shard};
use relight::render::aov::Layout;
use relight::render::{Film, FixedRgb, Region};
use std::path::{Path, PathBuf};

#[path = "recipe.rs"]
mod recipe;
use recipe::Recipe;

/// What this target reads besides bytes and numbers.
trait Choices {
    /// A number that is usually small and sometimes extreme.
    fn small(&mut self) -> u32;
    /// A region of a `w × h` image, or now and then any four numbers.
    fn region(&mut self, w: u32, h: u32) -> Region;
}

impl Choices for Recipe<'_> {
    fn small(&mut self) -> u32 {
        match self.byte() % 8 {
            0 => u32::MAX - self.byte() as u32,
            1 => 1 << (self.byte() % 32),
            _ => self.byte() as u32 % 12,
        }
    }
    fn region(&mut self, w: u32, h: u32) -> Region {
        let v = [0; 4].map(|_| self.small() as usize);
        if self.byte() % 4 == 0 {
            Region { x0: v[0], y0: v[1], x1: v[2], y1: v[3] }
        } else {
            let (x0, y0) = (v[0] % w.max(1) as usize, v[1] % h.max(1) as usize);
            Region { x0, y0, x1: (x0 + 1 + v[2]).min(w as usize), y1: (y0 + 1 + v[3]).min(h as usize) }
        }
    }
}

/// Bytes of a file from the recipe, with a valid checksum.
fn sealed(r: &mut Recipe) -> Vec<u8> {
    let (w, h) = (r.small().max(1) % 64, r.small().max(1) % 64);
    let region = r.region(w, h);
    let shard = Shard { index: r.small(), count: r.small() };
    let (spp_total, first, spp) = (r.small(), r.small(), r.small());
    let pixels = region.x1.saturating_sub(region.x0).saturating_mul(region.y1.saturating_sub(region.y0)).min(4096);
    let layout = Layout::from_mask(r.byte() as u32 % 4 * 3).unwrap_or_default();
    let sum = (0..pixels * layout.stride())
        .map(|_| {
            FixedRgb([0; 3].map(|_| match r.byte() % 4 {
                0 => i128::MAX - r.byte() as i128,
                1 => -(1i128 << (r.byte() % 127)),
                _ => r.byte() as i128 * 12345,
            }))
        })
        .collect();
    let film = Film { width: w as usize, height: h as usize, region, sum, layout, light: Default::default(), spp, first_sample: first };
    let key = String::from_utf8_lossy(&[0; 8].map(|_| r.byte())).into_owned();
    let mut b = checkpoint::to_bytes(&Accumulation { film, key, shard, spp_total });
    // Sometimes cut or grow the file and seal it again.
    match r.byte() % 8 {
        0 => b.truncate(b.len().saturating_sub(9 + r.byte() as usize)),
        1 => b.extend(std::iter::repeat_n(0, r.byte() as usize)),
        _ => return b,
    }
    let n = b.len().saturating_sub(8);
    let sum = checkpoint::checksum(&b[..n]).to_le_bytes();
    b.truncate(n);
    b.extend_from_slice(&sum);
    b
}

fn headers(r: &mut Recipe) -> Vec<Header> {
    let (w, h) = (1 + r.byte() as u32 % 16, 1 + r.byte() as u32 % 16);
    let spp_total = 1 + r.byte() as u32 % 16;
    (0..r.byte() % 9)
        .map(|i| {
            let shard = Shard { index: r.byte() as u32 % 5, count: 1 + r.byte() as u32 % 4 };
            let share = shard.share(spp_total);
            let cut = r.byte() % 4 == 0;
            Header {
                path: PathBuf::from(format!("part{i}.rla")),
                key: if r.byte() % 8 == 0 { "b".into() } else { "a".into() },
                size: (w as usize, h as usize),
                region: r.region(w, h),
                shard,
                spp_total,
                first_sample: share.start,
                spp: if cut { (share.len() as u32).saturating_sub(1) } else { share.len() as u32 },
                layout: Layout::from_mask(r.byte() as u32 % 4 * 3).unwrap_or_default(),
            }
        })
        .collect()
}

fuzz_target!(|data: &[u8]| {
    let p = Path::new("fuzz.rla");
    let mut r = Recipe(data);
    match r.byte() % 3 {
        0 => {
            let _ = checkpoint::load_bytes(r.0, p);
        }
        1 => {
            let b = sealed(&mut r);
            if let Ok(acc) = checkpoint::load_bytes(&b, p) {
                assert_eq!(checkpoint::to_bytes(&acc), b, "a file that loads saves to the same bytes");
                let film = Film::of_region(acc.film.width, acc.film.height, acc.film.region, 0)
                    .with_layout(acc.film.layout);
                let _ = checkpoint::check_resume(&acc, p, &film, acc.shard, acc.spp_total);
                let _ = relight::render::aov::Output::of_film(&acc.film);
            }
        }
        _ => {
            let hs = headers(&mut r);
            let allow = r.byte() % 2 == 0;
            if let Ok(plan) = relight::render::merge::plan(&hs, allow) {
                // A plan covers the image exactly, each shard once.
                let area: usize = plan.tiles.iter().map(|t| t.region.area()).sum();
                assert_eq!(area, plan.size.0 * plan.size.1);
            }
        }
    }
});
