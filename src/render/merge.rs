//! Putting a render's shards and tiles back together (`relight merge`).
//!
//! Each part is an accumulation file ([`super::checkpoint`]): the exact sums of a share of the
//! samples ([`Shard`](super::checkpoint::Shard)) of a region of the pixels. Parts of one region add up (fixed-point sums:
//! exactly, in any order) and are divided by their total sample count, with the same formula
//! as a render on one machine ([`Film::image`]), so the merged image is that render's, bit for
//! bit. Before any sums are read, the parts' headers are checked as a set: one render
//! (the same key, size and sample count), regions that tile the image, every shard of every
//! region present once, and complete unless partial parts are allowed.

use super::aov::Output;
use super::checkpoint::{self, Header};
use super::film::{FixedRgb, Region};
use super::Film;
use crate::{Error, Result};

/// One region of the image and the parts that hold it.
#[derive(Clone, Debug)]
pub struct Tile {
    /// The pixels.
    pub region: Region,
    /// Indices of its parts in the headers given to [`plan`].
    pub parts: Vec<usize>,
    /// Samples per pixel the parts hold together.
    pub spp: u64,
}

/// What [`plan`] found: the parts grouped by region.
#[derive(Clone, Debug)]
pub struct Plan {
    /// The whole image's size.
    pub size: (usize, usize),
    /// The render's samples per pixel.
    pub spp_total: u32,
    /// The tiles, in the order their first part was given.
    pub tiles: Vec<Tile>,
    /// Whether some part holds less than its share (only with `allow_partial`).
    pub partial: bool,
}

fn refuse(m: String) -> Error {
    Error::Invalid(m)
}

fn name(h: &Header) -> String {
    h.path.display().to_string()
}

/// The settings in which two keys differ, as `name: a ≠ b` (the keys are JSON objects).
fn key_difference(a: &str, b: &str) -> String {
    let (Ok(serde_json::Value::Object(x)), Ok(serde_json::Value::Object(y))) =
        (serde_json::from_str::<serde_json::Value>(a), serde_json::from_str::<serde_json::Value>(b))
    else {
        return "the settings differ".into();
    };
    let mut names: Vec<&String> = x.keys().chain(y.keys()).collect();
    names.sort();
    names.dedup();
    let none = serde_json::Value::Null;
    let d: Vec<String> = names
        .into_iter()
        .filter(|k| x.get(*k) != y.get(*k))
        .map(|k| format!("{k}: {} ≠ {}", x.get(k).unwrap_or(&none), y.get(k).unwrap_or(&none)))
        .collect();
    d.join(", ")
}

/// Checks that `headers` are the parts of one render and groups them by region; an error names
/// the files at fault: another render's part (and the settings that differ), overlapping
/// regions, a shard given twice, missing shards or pixels, a partial part (unless
/// `allow_partial`).
pub fn plan(headers: &[Header], allow_partial: bool) -> Result<Plan> {
    let first = headers.first().ok_or_else(|| refuse("give the parts to merge".into()))?;
    for h in headers {
        // What `read_header` checks, for headers made otherwise.
        let r = h.region;
        if !r.is_inside(h.size.0, h.size.1) || h.shard.index >= h.shard.count {
            return Err(refuse(format!("{}: shard {} of region {r} is not part of an image", name(h), h.shard)));
        }
    }
    for h in &headers[1..] {
        if h.size != first.size {
            return Err(refuse(format!(
                "{} is part of a {}×{} image, {} of a {}×{} one (--size)",
                name(first),
                first.size.0,
                first.size.1,
                name(h),
                h.size.0,
                h.size.1
            )));
        }
        if h.key != first.key {
            return Err(refuse(format!(
                "{} and {} are parts of different renders ({})",
                name(first),
                name(h),
                key_difference(&first.key, &h.key)
            )));
        }
        if h.spp_total != first.spp_total {
            return Err(refuse(format!(
                "{} is part of a {}-spp render, {} of a {}-spp one (--spp)",
                name(first),
                first.spp_total,
                name(h),
                h.spp_total
            )));
        }
    }
    let mut tiles: Vec<Tile> = Vec::new();
    for (i, h) in headers.iter().enumerate() {
        match tiles.iter_mut().find(|t| t.region == h.region) {
            Some(t) => t.parts.push(i),
            None => {
                if let Some(t) = tiles.iter().find(|t| t.region.overlaps(&h.region)) {
                    let o = &headers[t.parts[0]];
                    return Err(refuse(format!(
                        "{} holds region {} and {} region {}: they overlap without being the same tile",
                        name(o),
                        o.region,
                        name(h),
                        h.region
                    )));
                }
                tiles.push(Tile { region: h.region, parts: vec![i], spp: 0 });
            }
        }
    }
    let mut partial = false;
    for t in &mut tiles {
        check_shards(headers, t, allow_partial)?;
        partial |= t.parts.iter().any(|&i| !headers[i].is_complete());
        t.spp = t.parts.iter().map(|&i| headers[i].spp as u64).sum();
    }
    check_coverage(first.size, &tiles, headers)?;
    Ok(Plan { size: first.size, spp_total: first.spp_total, tiles, partial })
}

/// Every shard of a tile present once, all of one count, and complete unless allowed.
fn check_shards(headers: &[Header], t: &Tile, allow_partial: bool) -> Result<()> {
    let of = |h: &Header| {
        if h.region == Region::full(h.size.0, h.size.1) {
            String::new()
        } else {
            format!(" of region {}", h.region)
        }
    };
    let h0 = &headers[t.parts[0]];
    let m = h0.shard.count;
    let mut seen: Vec<Option<usize>> = vec![None; m as usize];
    for &i in &t.parts {
        let h = &headers[i];
        if h.shard.count != m {
            return Err(refuse(format!(
                "{} is shard {} and {} shard {}{}: a render's shards must all be of one count",
                name(h0),
                h0.shard,
                name(h),
                h.shard,
                of(h)
            )));
        }
        if let Some(j) = seen[h.shard.index as usize] {
            return Err(refuse(format!(
                "{} and {} are both shard {}{}: give each shard once",
                name(&headers[j]),
                name(h),
                h.shard,
                of(h)
            )));
        }
        seen[h.shard.index as usize] = Some(i);
        if !h.is_complete() && !allow_partial {
            let share = h.shard.share(h.spp_total);
            return Err(refuse(format!(
                "{} is partial: it holds {} of the {} samples of shard {} (samples {}..{}); finish it with the same command plus --resume {}, or merge with --allow-partial",
                name(h),
                h.spp,
                share.len(),
                h.shard,
                share.start,
                share.end,
                name(h)
            )));
        }
    }
    let missing: Vec<String> = (0..m).filter(|&k| seen[k as usize].is_none()).map(|k| k.to_string()).collect();
    if !missing.is_empty() {
        return Err(refuse(format!(
            "shard{} {} of {m}{}{} missing (given: {})",
            if missing.len() > 1 { "s" } else { "" },
            missing.join(", "),
            of(h0),
            if missing.len() > 1 { " are" } else { " is" },
            t.parts.iter().map(|&i| name(&headers[i])).collect::<Vec<_>>().join(", ")
        )));
    }
    Ok(())
}

/// The tiles (pairwise disjoint) cover the image.
fn check_coverage(size: (usize, usize), tiles: &[Tile], headers: &[Header]) -> Result<()> {
    let covered: usize = tiles.iter().map(|t| t.region.area()).sum();
    if covered == size.0 * size.1 {
        return Ok(());
    }
    // Disjoint tiles with too small an area: find a pixel none holds, to name it.
    let hole = (0..size.1)
        .flat_map(|y| (0..size.0).map(move |x| (x, y)))
        .find(|&(x, y)| tiles.iter().all(|t| t.region.index(x, y).is_none()))
        .unwrap_or((0, 0));
    let given: Vec<String> = tiles.iter().map(|t| format!("{} ({})", t.region, name(&headers[t.parts[0]]))).collect();
    Err(refuse(format!(
        "the parts cover {covered} of the {}×{} image's {} pixels: pixel {},{} is in no region (given: {})",
        size.0,
        size.1,
        size.0 * size.1,
        hole.0,
        hole.1,
        given.join(", ")
    )))
}

/// Reads the parts of `plan` one at a time, a piece at a time, and puts them together into the
/// image and its passes, with the formula of a render on one machine. Each part's checksum is
/// checked, and its header must still say what it said. Memory: the outputs and one tile's
/// sums.
pub fn merge(headers: &[Header], plan: &Plan, budget: &crate::budget::MemoryBudget) -> Result<Output> {
    let (w, h) = plan.size;
    let layout = headers[0].layout;
    if let Some(o) = headers.iter().find(|o| o.layout != layout) {
        return Err(refuse(format!("{} holds other passes than {} (--aov)", name(o), name(&headers[0]))));
    }
    let what = format!("the merged {w}×{h} image");
    budget.charge(&headers[0].path, &what, (w * h) as u64 * Output::bytes_per_pixel(layout))?;
    let light = std::sync::Arc::new(super::aov::LightSet::from_key(&headers[0].key)?);
    if light.lpes.len() != layout.light() {
        return Err(refuse(format!("{}: its key and its layers disagree on the light-path passes", name(&headers[0]))));
    }
    let mut out = Output::empty(w, h, layout, &light.names);
    for t in &plan.tiles {
        let r = t.region;
        let what = format!("the sums of region {r}");
        budget.charge(&headers[t.parts[0]].path, &what, r.area() as u64 * 48 * layout.stride() as u64)?;
        let mut sum = vec![FixedRgb::default(); r.area() * layout.stride()];
        for &i in &t.parts {
            checkpoint::add_sums(&headers[i], &mut sum)?;
        }
        let spp = u32::try_from(t.spp).map_err(|_| refuse(format!("region {r} holds more than 2^32 samples")))?;
        let film = Film { width: w, height: h, region: r, sum, layout, light: light.clone(), spp, first_sample: 0 };
        out.paste(&Output::of_film(&film), r);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::checkpoint::Shard;

    fn header(name: &str, region: Region, index: u32, count: u32, spp: u32) -> Header {
        let share = Shard { index, count }.share(8);
        Header {
            path: name.into(),
            key: "{}".into(),
            size: (4, 4),
            region,
            shard: Shard { index, count },
            spp_total: 8,
            first_sample: share.start,
            spp,
            layout: Default::default(),
        }
    }

    /// Headers that `read_header` would refuse, made directly (found by fuzzing the plan: a
    /// shard index past its count once indexed out of bounds): errors, not panics.
    #[test]
    fn impossible_headers_are_refused() {
        let full = Region::full(4, 4);
        let bad = [
            header("a", full, 3, 2, 4),
            header("b", Region { x0: 3, y0: 0, x1: 1, y1: 4 }, 0, 1, 8),
            header("c", Region { x0: 0, y0: 0, x1: 5, y1: 4 }, 0, 1, 8),
        ];
        for h in bad {
            let e = plan(std::slice::from_ref(&h), true).unwrap_err().to_string();
            assert!(e.contains("is not part of an image"), "{e}");
        }
        assert!(plan(&[], false).is_err());
    }

    #[test]
    fn a_whole_set_plans_into_tiles() {
        let top = Region { x0: 0, y0: 0, x1: 4, y1: 1 };
        let rest = Region { x0: 0, y0: 1, x1: 4, y1: 4 };
        let hs = [header("a", rest, 1, 2, 4), header("b", top, 0, 1, 8), header("c", rest, 0, 2, 4)];
        let p = plan(&hs, false).unwrap();
        assert_eq!(p.tiles.len(), 2);
        assert_eq!((p.tiles[0].region, p.tiles[0].parts.clone(), p.tiles[0].spp), (rest, vec![0, 2], 8));
        assert!(!p.partial);
        // One part short of its share: refused, or planned as partial when allowed.
        let short = [header("a", rest, 1, 2, 3), hs[1].clone(), hs[2].clone()];
        assert!(plan(&short, false).unwrap_err().to_string().contains("a is partial"));
        let p = plan(&short, true).unwrap();
        assert!(p.partial && p.tiles[0].spp == 7);
    }
}
