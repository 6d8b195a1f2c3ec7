//! Cutting a render into tasks: shards of the samples (`--shard`), tiles of the pixels
//! (`--region`) and frames (`--frames`, `--frame`, `--turntable`), and the output names they
//! take.

use anyhow::{bail, Context, Result};
use relight::render::checkpoint::Shard;
use relight::render::Region;
use std::ops::RangeInclusive;
use std::path::{Path, PathBuf};

/// Most frames one `--frames` range may hold.
pub const MAX_FRAMES: u32 = 1_000_000;

/// Most shards a render may be cut into.
pub const MAX_SHARDS: u32 = 1 << 20;

/// The extension of accumulation files, which `relight merge` reads.
pub const ACCUMULATION_EXT: &str = "rla";

/// What a render task is: its share of the samples and pixels, and its frames.
#[derive(Clone, Debug)]
pub struct Tasks {
    /// The share of every pixel's samples.
    pub shard: Shard,
    /// The pixels rendered.
    pub region: Region,
    /// The frames rendered, in order.
    pub frames: RangeInclusive<u32>,
    /// Whether frames were asked for (then `#` in the output name is the frame number).
    pub numbered: bool,
    /// Whether the output is an accumulation file (`.rla`) rather than an image.
    pub accumulate: bool,
}

/// `K/M`: shard K (from 0) of M.
pub fn parse_shard(s: &str, spp: u32) -> Result<Shard> {
    let (k, m) = s.split_once('/').with_context(|| format!("--shard: expected K/M (e.g. 0/4), got {s:?}"))?;
    let k: u32 = k.trim().parse().with_context(|| format!("--shard {s}: K"))?;
    let m: u32 = m.trim().parse().with_context(|| format!("--shard {s}: M"))?;
    if m == 0 || m > MAX_SHARDS || k >= m {
        bail!("--shard {s}: needs 0 ≤ K < M ≤ {MAX_SHARDS}");
    }
    if m > spp {
        bail!("--shard {s}: {m} shards of --spp {spp} would leave some without a sample; use at most {spp}");
    }
    Ok(Shard { index: k, count: m })
}

/// `X0,Y0,X1,Y1`: the pixels `[X0, X1) × [Y0, Y1)` of a `w × h` image.
pub fn parse_region(s: &str, (w, h): (usize, usize)) -> Result<Region> {
    let v: Vec<usize> = s
        .split(',')
        .map(|x| x.trim().parse::<usize>())
        .collect::<std::result::Result<_, _>>()
        .with_context(|| format!("--region: expected X0,Y0,X1,Y1 in pixels, got {s:?}"))?;
    let [x0, y0, x1, y1] = v[..] else { bail!("--region: expected four numbers X0,Y0,X1,Y1, got {s:?}") };
    if x0 >= x1 || y0 >= y1 || x1 > w || y1 > h {
        bail!("--region {s}: needs X0 < X1 ≤ {w} and Y0 < Y1 ≤ {h} (the --size)");
    }
    Ok(Region { x0, y0, x1, y1 })
}

/// `--frames A..B` (inclusive) or `--frame K`; `None` when neither is given.
pub fn parse_frames(frames: Option<&str>, frame: Option<u32>) -> Result<Option<RangeInclusive<u32>>> {
    if let Some(k) = frame {
        return Ok(Some(k..=k));
    }
    let Some(s) = frames else { return Ok(None) };
    let (a, b) = s.split_once("..").with_context(|| format!("--frames: expected A..B (e.g. 1..120), got {s:?}"))?;
    let a: u32 = a.trim().parse().with_context(|| format!("--frames {s}: A"))?;
    let b: u32 = b.trim().trim_start_matches('=').parse().with_context(|| format!("--frames {s}: B"))?;
    if a > b || b - a >= MAX_FRAMES {
        bail!("--frames {s}: needs A ≤ B and at most {MAX_FRAMES} frames");
    }
    Ok(Some(a..=b))
}

/// Whether `path` names an accumulation file.
pub fn is_accumulation(path: &Path) -> bool {
    path.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case(ACCUMULATION_EXT))
}

/// `template` with its runs of `#` in the file name replaced by frame `k`, zero-padded to each
/// run's length (`out_####.png`, 7: `out_0007.png`; a number longer than the run is written
/// whole).
pub fn frame_path(template: &Path, k: u32) -> PathBuf {
    let Some(name) = template.file_name().and_then(|n| n.to_str()) else { return template.to_path_buf() };
    let mut out = String::new();
    let mut chars = name.chars().peekable();
    while let Some(c) = chars.next() {
        if c != '#' {
            out.push(c);
            continue;
        }
        let mut width = 1;
        while chars.peek() == Some(&'#') {
            chars.next();
            width += 1;
        }
        out.push_str(&format!("{k:0width$}"));
    }
    template.with_file_name(out)
}

/// Whether the output name has a `#` to number frames with.
pub fn has_frame_number(template: &Path) -> bool {
    template.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.contains('#'))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_numbers_fill_the_hashes() {
        assert_eq!(frame_path(Path::new("a/out_####.png"), 7), PathBuf::from("a/out_0007.png"));
        assert_eq!(frame_path(Path::new("f#.exr"), 123), PathBuf::from("f123.exr"));
        assert_eq!(frame_path(Path::new("x_##_y_###.rla"), 5), PathBuf::from("x_05_y_005.rla"));
        // Only the file name is numbered.
        assert_eq!(frame_path(Path::new("#/o.png"), 5), PathBuf::from("#/o.png"));
    }

    #[test]
    fn task_flags_parse_and_refuse() {
        assert_eq!(parse_shard("3/8", 64).unwrap(), Shard { index: 3, count: 8 });
        for bad in ["8/8", "1/0", "a/2", "2", "-1/4", "0/65"] {
            assert!(parse_shard(bad, 64).is_err(), "{bad}");
        }
        assert_eq!(parse_region("0,8,16,32", (16, 32)).unwrap(), Region { x0: 0, y0: 8, x1: 16, y1: 32 });
        for bad in ["0,0,17,1", "4,0,4,1", "0,0,1", "0,0,1,1,1", "a,0,1,1"] {
            assert!(parse_region(bad, (16, 32)).is_err(), "{bad}");
        }
        assert_eq!(parse_frames(Some("1..120"), None).unwrap(), Some(1..=120));
        assert_eq!(parse_frames(Some("4..=4"), None).unwrap(), Some(4..=4));
        assert_eq!(parse_frames(None, Some(9)).unwrap(), Some(9..=9));
        assert!(parse_frames(Some("5..4"), None).is_err());
        assert!(parse_frames(Some("0..4294967295"), None).is_err());
    }
}
