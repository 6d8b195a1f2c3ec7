//! Streaming a render in progress to the [tev](https://github.com/Tom94/tev) HDR viewer over its
//! TCP protocol, as pbrt-v4's `--display-server` does.
//!
//! Packets, as tev's `Ipc.cpp` writes and reads them (little-endian): a `u32` byte count of the
//! whole packet (these 4 bytes included), a `u8` type, then the fields; strings end with a NUL,
//! booleans are one byte.
//!
//! | type | fields |
//! |---|---|
//! | 2 `CloseImage` | name |
//! | 4 `CreateImage` | grab focus, name, `i32` width, height, channel count, the channel names |
//! | 6 `UpdateImageV3` | grab focus, name, `i32` channel count, the channel names, `i32` x, y, width, height of the block, `i64` offset per channel, `i64` stride per channel, then the `f32` samples |
//!
//! relight creates the image once (named after the output file, with the channels an EXR
//! output would have), then sends the whole image after each pass as updates of bands of rows,
//! each band's channels one after another (offset `c · pixels`, stride 1), so that no packet
//! holds more than [`MAX_PACKET_FLOATS`] samples.

use crate::{Error, Result};
use std::io::Write;
use std::net::{TcpStream, ToSocketAddrs};
use std::time::Duration;

/// tev's default port.
pub const DEFAULT_PORT: u16 = 14158;

/// How long connecting may take before `--tev` is an error.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(3);

/// Most samples in one update packet (64 MB).
pub const MAX_PACKET_FLOATS: usize = 1 << 24;

/// Packet types.
const CLOSE_IMAGE: u8 = 2;
const CREATE_IMAGE: u8 = 4;
const UPDATE_IMAGE_V3: u8 = 6;

/// A packet being written: the byte count is filled in by [`Packet::finish`].
struct Packet(Vec<u8>);

impl Packet {
    fn new(kind: u8) -> Packet {
        let mut b = vec![0; 4];
        b.push(kind);
        Packet(b)
    }
    fn flag(mut self, v: bool) -> Packet {
        self.0.push(v as u8);
        self
    }
    fn text(mut self, s: &str) -> Packet {
        // A NUL inside a name would end it early: tev's names are C strings.
        self.0.extend(s.bytes().filter(|&b| b != 0));
        self.0.push(0);
        self
    }
    fn int(mut self, v: i32) -> Packet {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn long(mut self, v: i64) -> Packet {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn finish(mut self) -> Vec<u8> {
        let n = self.0.len() as u32;
        self.0[..4].copy_from_slice(&n.to_le_bytes());
        self.0
    }
}

/// The `CreateImage` packet of a `width × height` image named `name` with `channels`.
pub fn create_image(name: &str, (width, height): (usize, usize), channels: &[&str]) -> Vec<u8> {
    let mut p = Packet::new(CREATE_IMAGE).flag(true).text(name).int(width as i32).int(height as i32);
    p = p.int(channels.len() as i32);
    for c in channels {
        p = p.text(c);
    }
    p.finish()
}

/// The `CloseImage` packet of the image named `name`.
pub fn close_image(name: &str) -> Vec<u8> {
    Packet::new(CLOSE_IMAGE).text(name).finish()
}

/// The `UpdateImageV3` packets that send the whole of a `width × height` image's `channels`
/// (name, samples row by row), in bands of rows.
pub fn update_image(name: &str, (width, height): (usize, usize), channels: &[(&str, &[f32])]) -> Vec<Vec<u8>> {
    let per_row = (width * channels.len()).max(1);
    let band = (MAX_PACKET_FLOATS / per_row).clamp(1, height.max(1));
    (0..height)
        .step_by(band)
        .map(|y0| {
            let rows = band.min(height - y0);
            let n = rows * width;
            let mut p = Packet::new(UPDATE_IMAGE_V3).flag(false).text(name).int(channels.len() as i32);
            for (c, _) in channels {
                p = p.text(c);
            }
            p = p.int(0).int(y0 as i32).int(width as i32).int(rows as i32);
            for k in 0..channels.len() {
                p = p.long((k * n) as i64);
            }
            for _ in channels {
                p = p.long(1);
            }
            p.0.reserve(4 * n * channels.len());
            for (_, data) in channels {
                for v in &data[y0 * width..y0 * width + n] {
                    p.0.extend_from_slice(&v.to_le_bytes());
                }
            }
            p.finish()
        })
        .collect()
}

/// A connection to a tev viewer showing one image.
pub struct Tev {
    stream: TcpStream,
    /// The image created in tev, if any.
    created: Option<String>,
}

impl Tev {
    /// Connects to tev at `addr` (`HOST:PORT`, or `HOST` for port [`DEFAULT_PORT`]), within a
    /// few seconds.
    pub fn connect(addr: &str) -> Result<Tev> {
        let fail = |m: String| {
            Error::Invalid(format!("--tev {addr}: {m} (start tev first: it listens on port {DEFAULT_PORT} by default)"))
        };
        let with_port = if addr.rsplit_once(':').is_some_and(|(_, p)| p.parse::<u16>().is_ok()) {
            addr.to_string()
        } else {
            format!("{addr}:{DEFAULT_PORT}")
        };
        let addrs: Vec<_> = with_port.to_socket_addrs().map_err(|e| fail(format!("cannot resolve: {e}")))?.collect();
        let mut last = None;
        for a in &addrs {
            match TcpStream::connect_timeout(a, CONNECT_TIMEOUT) {
                Ok(stream) => {
                    let _ = stream.set_nodelay(true);
                    let _ = stream.set_write_timeout(Some(Duration::from_secs(30)));
                    return Ok(Tev { stream, created: None });
                }
                Err(e) => last = Some(e),
            }
        }
        Err(fail(match last {
            Some(e) => format!("cannot connect: {e}"),
            None => "the name has no address".into(),
        }))
    }

    /// Sends image `name`: its channels (name, samples row by row) of a `size` image, creating
    /// it in tev first (closing an older one of the same name).
    pub fn send(&mut self, name: &str, size: (usize, usize), channels: &[(&str, &[f32])]) -> std::io::Result<()> {
        if self.created.as_deref() != Some(name) {
            let names: Vec<&str> = channels.iter().map(|c| c.0).collect();
            self.stream.write_all(&close_image(name))?;
            self.stream.write_all(&create_image(name, size, &names))?;
            self.created = Some(name.to_string());
        }
        for p in update_image(name, size, channels) {
            self.stream.write_all(&p)?;
        }
        self.stream.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bands: a packet never holds more than the cap, the bands cover the rows once, and the
    /// byte count is the packet's length.
    #[test]
    fn updates_are_banded_and_sized() {
        let (w, h) = (3000, 2000);
        let data = vec![0.5f32; w * h];
        let chans: Vec<(&str, &[f32])> = ["R", "G", "B", "A"].iter().map(|c| (*c, data.as_slice())).collect();
        let packets = update_image("x", (w, h), &chans);
        assert!(packets.len() > 1);
        let mut rows = 0;
        for p in &packets {
            assert_eq!(u32::from_le_bytes(p[..4].try_into().unwrap()) as usize, p.len());
            let floats = (p.len() - 4 - 1 - 1 - 2 - 4 - 8 - 16 - 4 * 16) / 4;
            assert!(floats <= MAX_PACKET_FLOATS, "{floats}");
            rows += floats / (4 * w);
        }
        assert_eq!(rows, h);
    }
}
