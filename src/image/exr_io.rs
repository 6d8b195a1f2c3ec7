//! OpenEXR through the `exr` crate: RGB, RGBA and Y layers; half, float and uint samples;
//! scanline and tiled files; mip-mapped files (level 0 is read); every codec the crate
//! decodes (none, RLE, ZIP, PIZ, PXR24, B44, B44A, DWAA, DWAB). HTJ2K and deep data are
//! refused with a message naming the reason.

use super::types::{EnvmapAttr, FileFormat, FileInfo, WriteOptions};
use super::{atomic, Image, Limits};
use crate::{Error, Result};
use exr::meta::attribute::EnvironmentMap;
use exr::prelude as ex;
use exr::prelude::{ReadChannels, ReadLayers, WritableImage};
use glam::Vec3;
use std::path::Path;

fn exr_err(path: &Path, e: exr::error::Error) -> Error {
    match e {
        exr::error::Error::NotSupported(m) => {
            Error::format(path, format!("OpenEXR feature not supported by the exr crate: {m}"))
        }
        exr::error::Error::Invalid(m) => Error::format(path, format!("invalid OpenEXR file: {m}")),
        exr::error::Error::Io(io) => {
            if io.kind() == std::io::ErrorKind::UnexpectedEof {
                Error::format(path, "OpenEXR file is truncated")
            } else {
                Error::io(path, io)
            }
        }
        exr::error::Error::Aborted => Error::format(path, "reading the OpenEXR file was aborted"),
    }
}

/// A short lowercase name of an OpenEXR compression method.
pub(crate) fn compression_name(c: ex::Compression) -> String {
    use ex::Compression::*;
    match c {
        Uncompressed => "none".into(),
        RLE => "rle".into(),
        ZIP1 => "zips".into(),
        ZIP16 => "zip".into(),
        PIZ => "piz".into(),
        PXR24 => "pxr24".into(),
        B44 => "b44".into(),
        B44A => "b44a".into(),
        DWAA(_) => "dwaa".into(),
        DWAB(_) => "dwab".into(),
        other => format!("{other}").to_lowercase(),
    }
}

fn sample_type_name(t: ex::SampleType) -> &'static str {
    match t {
        ex::SampleType::F16 => "half",
        ex::SampleType::F32 => "float",
        ex::SampleType::U32 => "uint",
    }
}

/// The last component of a channel name (`"diffuse.R"` → `"R"`).
fn base_name(name: &str) -> &str {
    name.rsplit('.').next().unwrap_or(name)
}

/// Decodes an OpenEXR file held in memory.
pub fn decode_exr(bytes: &[u8], path: &Path, limits: &Limits) -> Result<(Image, FileInfo)> {
    let meta =
        exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(bytes), false).map_err(|e| exr_err(path, e))?;
    let header = meta
        .headers
        .iter()
        .find(|h| !h.deep)
        .ok_or_else(|| Error::format(path, "OpenEXR deep data is not supported (no flat layer found)"))?;
    if matches!(header.compression, ex::Compression::HTJ2K32 | ex::Compression::HTJ2K256) {
        return Err(Error::format(
            path,
            format!(
                "OpenEXR compression {} (HTJ2K) is not supported by the exr crate; \
                 recompress the file, e.g. `oiiotool in.exr --compression zip -o out.exr`",
                header.compression
            ),
        ));
    }
    let (w, h) = (header.layer_size.width(), header.layer_size.height());
    limits.check(path, w as u64, h as u64)?;
    let descs: Vec<(String, ex::SampleType)> =
        header.channels.list.iter().map(|c| (c.name.to_string(), c.sample_type)).collect();
    let compression = compression_name(header.compression);
    let envmap = header.own_attributes.environment_map.map(|e| match e {
        EnvironmentMap::LatitudeLongitude => EnvmapAttr::LatLong,
        EnvironmentMap::Cube => EnvmapAttr::Cube,
    });

    let image = ex::read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_buffered(std::io::Cursor::new(bytes))
        .map_err(|e| exr_err(path, e))?;
    let layer = &image.layer_data;
    let (lw, lh) = (layer.size.width(), layer.size.height());
    if lw != w || lh != h {
        return Err(Error::format(path, "OpenEXR layer size differs from its header"));
    }
    let find = |n: &str| layer.channel_data.list.iter().find(|c| base_name(&c.name.to_string()) == n);
    let to_vec = |c: &ex::AnyChannel<ex::FlatSamples>| -> Vec<f32> { c.sample_data.values_as_f32().collect() };
    let n = w * h;
    let (planes, kind): (Vec<Vec<f32>>, &str) = match (find("R"), find("G"), find("B"), find("Y")) {
        (Some(r), Some(g), Some(b), _) => (vec![to_vec(r), to_vec(g), to_vec(b)], "RGB"),
        (_, _, _, Some(y)) => (vec![to_vec(y)], "Y"),
        _ if layer.channel_data.list.len() == 1 => (vec![to_vec(&layer.channel_data.list[0])], "Y"),
        _ => {
            let names: Vec<&str> = descs.iter().map(|d| d.0.as_str()).collect();
            return Err(Error::format(
                path,
                format!("OpenEXR layer has no R,G,B or Y channels (channels: {})", names.join(", ")),
            ));
        }
    };
    if planes.iter().any(|p| p.len() != n) {
        return Err(Error::format(path, "OpenEXR channel has the wrong number of samples"));
    }
    let pixels = (0..n)
        .map(|i| {
            if planes.len() == 3 {
                Vec3::new(planes[0][i], planes[1][i], planes[2][i])
            } else {
                Vec3::splat(planes[0][i])
            }
        })
        .collect();
    let has_alpha = find("A").is_some();
    let mut types: Vec<&str> = descs.iter().map(|d| sample_type_name(d.1)).collect();
    types.dedup();
    let channels = format!("{}{} {}", kind, if has_alpha { "A" } else { "" }, types.join("/"));
    let info = FileInfo { format: FileFormat::Exr, width: w, height: h, channels, compression, envmap };
    Ok((Image { width: w, height: h, pixels }, info))
}

/// Writes a linear float RGB OpenEXR (ZIP, scanlines) atomically, with the optional
/// `envmap` attribute and display window of `opts`.
pub fn write_exr(path: &Path, img: &Image, opts: &WriteOptions) -> Result<()> {
    let attrs = ex::LayerAttributes {
        environment_map: opts.envmap.map(|e| match e {
            EnvmapAttr::LatLong => EnvironmentMap::LatitudeLongitude,
            EnvmapAttr::Cube => EnvironmentMap::Cube,
        }),
        ..Default::default()
    };
    let enc = ex::Encoding {
        compression: ex::Compression::ZIP16,
        blocks: ex::Blocks::ScanLines,
        line_order: ex::LineOrder::Increasing,
    };
    let w = img.width;
    let channels = ex::SpecificChannels::rgb(|p: ex::Vec2<usize>| {
        let c = img.pixels[p.y() * w + p.x()];
        (c.x, c.y, c.z)
    });
    let layer = ex::Layer::new((img.width, img.height), attrs, enc, channels);
    let mut image = ex::Image::from_layer(layer);
    if let Some((dw, dh)) = opts.exr_display_window {
        image.attributes.display_window = ex::IntegerBounds::from_dimensions((dw, dh));
    }
    atomic::write_atomic(path, |wr| image.write().to_buffered(wr).map_err(|e| exr_err(path, e)))
}

/// One channel of an OpenEXR file to write ([`write_exr_channels`]): its full name
/// (`R`, `albedo.G`) and its samples, row by row.
pub struct ExrChannel<'a> {
    /// The channel's name.
    pub name: String,
    /// Its samples.
    pub data: &'a [f32],
}

/// Writes a `width × height` OpenEXR of any channels (ZIP, scanlines) atomically, as half or
/// float samples, with the string attributes `metadata` in its header (UTF-8, as OpenEXR's
/// own library stores strings).
pub fn write_exr_channels(
    path: &Path,
    (width, height): (usize, usize),
    channels: &[ExrChannel],
    half: bool,
    metadata: &[(String, String)],
) -> Result<()> {
    use exr::prelude::{AnyChannel, AnyChannels, AttributeValue, FlatSamples, SmallVec, Text};
    let text = |s: &str| Text::from_bytes_unchecked(SmallVec::from_slice(s.as_bytes()));
    let list: SmallVec<[AnyChannel<FlatSamples>; 4]> = channels
        .iter()
        .map(|c| {
            let samples = if half {
                FlatSamples::F16(c.data.iter().map(|&x| exr::prelude::f16::from_f32(x)).collect())
            } else {
                FlatSamples::F32(c.data.to_vec())
            };
            AnyChannel::new(text(&c.name), samples)
        })
        .collect();
    let mut attrs = ex::LayerAttributes::default();
    for (k, v) in metadata {
        attrs.other.insert(text(k), AttributeValue::Text(text(v)));
    }
    attrs.software_name = Some(text(&format!("relight {}", env!("CARGO_PKG_VERSION"))));
    let enc = ex::Encoding {
        compression: ex::Compression::ZIP16,
        blocks: ex::Blocks::ScanLines,
        line_order: ex::LineOrder::Increasing,
    };
    let layer = ex::Layer::new((width, height), attrs, enc, AnyChannels::sort(list));
    let image = ex::Image::from_layer(layer);
    atomic::write_atomic(path, |wr| image.write().to_buffered(wr).map_err(|e| exr_err(path, e)))
}
