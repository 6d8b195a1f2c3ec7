//! One memory budget for a whole run.
//!
//! Every large allocation asks the budget first, with the bytes it is about to take: decoded
//! images (probes, textures, references), the film, the cube map and its light distributions,
//! the meshes and the BVH. The budget adds the requests up, so three images that each fit
//! cannot together exceed it; a request past it is a clear error naming what needed the
//! memory and how to raise the limit, raised before the allocation, so a hostile input ends
//! with a message rather than an abort when memory runs out.
//!
//! Requests are estimates made from the sizes a file or a flag claims (per-item constants
//! sit next to the code that allocates), and nothing is given back: the total approximates
//! the peak of a run that loads, builds, then renders.

use crate::{Error, Result};
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

/// The flag and variable that set the budget, for messages.
pub const BUDGET_FLAG: &str = "--max-memory (MiB) or RELIGHT_MAX_MEMORY_MB";

/// A memory budget shared by everything one command loads and builds.
#[derive(Debug)]
pub struct MemoryBudget {
    limit: u64,
    used: AtomicU64,
}

impl MemoryBudget {
    /// The default budget: 16 GiB.
    pub const DEFAULT_BYTES: u64 = 16 << 30;

    /// A budget of `limit` bytes.
    pub fn new(limit: u64) -> Arc<MemoryBudget> {
        Arc::new(MemoryBudget { limit, used: AtomicU64::new(0) })
    }

    /// The default budget, or `RELIGHT_MAX_MEMORY_MB` (in MiB) when it is set to a number.
    pub fn from_env() -> Arc<MemoryBudget> {
        let mb = std::env::var("RELIGHT_MAX_MEMORY_MB").ok().and_then(|v| v.trim().parse::<u64>().ok());
        MemoryBudget::new(mb.map_or(Self::DEFAULT_BYTES, |m| m.saturating_mul(1 << 20)))
    }

    /// The limit, in bytes.
    pub fn limit(&self) -> u64 {
        self.limit
    }

    /// Bytes granted so far.
    pub fn used(&self) -> u64 {
        self.used.load(Ordering::Relaxed)
    }

    /// Grants `bytes` for `what` (read from or made for `path`), or refuses them when the total
    /// would pass the limit. The error names `what`, its size and what is already granted.
    pub fn charge(&self, path: &Path, what: &str, bytes: u64) -> Result<()> {
        let mut used = self.used.load(Ordering::Relaxed);
        loop {
            let total = used.saturating_add(bytes);
            if total > self.limit {
                return Err(Error::Limit {
                    path: path.to_path_buf(),
                    msg: format!("{what} needs {}, with {} of the memory budget already taken", mib(bytes), mib(used)),
                    limit: self.limit >> 20,
                    flag: BUDGET_FLAG,
                });
            }
            match self.used.compare_exchange_weak(used, total, Ordering::Relaxed, Ordering::Relaxed) {
                Ok(_) => return Ok(()),
                Err(now) => used = now,
            }
        }
    }
}

/// `bytes` as MiB with one decimal, for messages.
fn mib(bytes: u64) -> String {
    format!("{:.1} MiB", bytes as f64 / (1u64 << 20) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_add_up_and_the_one_past_the_limit_is_refused() {
        let b = MemoryBudget::new(100 << 20);
        let p = Path::new("x");
        b.charge(p, "a", 40 << 20).unwrap();
        b.charge(p, "b", 40 << 20).unwrap();
        let e = b.charge(p, "decoding texture 2", 40 << 20).unwrap_err().to_string();
        assert!(e.contains("decoding texture 2 needs 40.0 MiB, with 80.0 MiB"), "{e}");
        assert!(e.contains("limit: 100") && e.contains("--max-memory"), "{e}");
        // The refused request took nothing; a smaller one still fits exactly.
        assert_eq!(b.used(), 80 << 20);
        b.charge(p, "c", 20 << 20).unwrap();
        assert!(b.charge(p, "d", 1).is_err());
        // A request near u64::MAX saturates instead of wrapping past the test.
        assert!(MemoryBudget::new(u64::MAX - 1).charge(p, "e", u64::MAX).is_err());
    }
}
