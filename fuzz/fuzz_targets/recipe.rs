//! The structure-aware targets' reader of their input: bytes as a recipe of choices.

/// Reads the recipe's bytes; zeros once the input runs out.
pub struct Recipe<'a>(pub &'a [u8]);

impl Recipe<'_> {
    /// The next byte.
    pub fn byte(&mut self) -> u8 {
        let (b, rest) = self.0.split_first().map_or((0, &[][..]), |(b, r)| (*b, r));
        self.0 = rest;
        b
    }

    /// A number that is usually small and sometimes huge.
    pub fn number(&mut self) -> u64 {
        match self.byte() % 8 {
            0 => u64::MAX - self.byte() as u64,
            1 => 1 << (self.byte() % 64),
            _ => self.byte() as u64,
        }
    }
}
