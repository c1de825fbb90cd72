//! A fast non-cryptographic 64-bit checksum for the prepared cache.
//!
//! Four independent lanes consume 32-byte stripes as little-endian u64
//! words, `lane ← rotl(lane + w·P₂, 31)·P₁` (the xxHash64 round), then the
//! lanes, the length and a short tail are merged and avalanched. It detects
//! accidental corruption (flipped bits, truncation, stale bytes) at memory
//! speed; it is no defence against deliberate tampering, which a private
//! cache file does not need to resist.

const P1: u64 = 0x9E37_79B1_85EB_CA87;
const P2: u64 = 0xC2B2_AE3D_27D4_EB4F;
const P3: u64 = 0x1656_67B1_9E37_79F9;
const P4: u64 = 0x85EB_CA77_C2B2_AE63;

#[inline]
fn round(lane: u64, w: u64) -> u64 {
    lane.wrapping_add(w.wrapping_mul(P2))
        .rotate_left(31)
        .wrapping_mul(P1)
}

fn word(b: &[u8]) -> u64 {
    let mut w = [0u8; 8];
    w[..b.len()].copy_from_slice(b);
    u64::from_le_bytes(w)
}

/// An incremental checksum over a sequence of byte slices; equal to the
/// checksum of their concatenation only up to the slice boundaries (each
/// slice is padded to 32 bytes), which is all the cache needs.
#[derive(Debug, Clone)]
pub(crate) struct Checksum {
    lanes: [u64; 4],
    len: u64,
}

impl Checksum {
    pub(crate) fn new(seed: u64) -> Self {
        Self {
            lanes: [
                seed.wrapping_add(P1).wrapping_add(P2),
                seed.wrapping_add(P2),
                seed,
                seed.wrapping_sub(P1),
            ],
            len: 0,
        }
    }

    /// Feeds one slice.
    pub(crate) fn update(&mut self, bytes: &[u8]) {
        let mut stripes = bytes.chunks_exact(32);
        for s in &mut stripes {
            for (k, lane) in self.lanes.iter_mut().enumerate() {
                *lane = round(*lane, word(&s[8 * k..8 * k + 8]));
            }
        }
        let tail = stripes.remainder();
        if !tail.is_empty() {
            for (k, lane) in self.lanes.iter_mut().enumerate() {
                let b = tail.get(8 * k..).unwrap_or(&[]);
                *lane = round(*lane, word(&b[..b.len().min(8)]) ^ P3);
            }
        }
        self.len = self.len.wrapping_add(bytes.len() as u64);
    }

    /// The checksum of everything fed so far.
    pub(crate) fn finish(&self) -> u64 {
        let [a, b, c, d] = self.lanes;
        let mut h = a
            .rotate_left(1)
            .wrapping_add(b.rotate_left(7))
            .wrapping_add(c.rotate_left(12))
            .wrapping_add(d.rotate_left(18));
        for l in self.lanes {
            h = (h ^ round(0, l)).wrapping_mul(P1).wrapping_add(P4);
        }
        h ^= self.len.wrapping_mul(P3);
        h ^= h >> 33;
        h = h.wrapping_mul(P2);
        h ^= h >> 29;
        h = h.wrapping_mul(P3);
        h ^ (h >> 32)
    }
}

/// The checksum of one byte slice.
#[must_use]
pub(crate) fn checksum(seed: u64, bytes: &[u8]) -> u64 {
    let mut c = Checksum::new(seed);
    c.update(bytes);
    c.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]
        #[test]
        fn any_single_bit_flip_changes_it(bytes in proptest::collection::vec(any::<u8>(), 1..300), at in any::<prop::sample::Index>(), bit in 0u8..8) {
            let mut flipped = bytes.clone();
            flipped[at.index(bytes.len())] ^= 1 << bit;
            prop_assert_ne!(checksum(7, &bytes), checksum(7, &flipped));
        }

        #[test]
        fn truncation_changes_it(bytes in proptest::collection::vec(any::<u8>(), 1..300), cut in any::<prop::sample::Index>()) {
            let n = cut.index(bytes.len());
            prop_assert_ne!(checksum(7, &bytes), checksum(7, &bytes[..n]));
        }
    }

    #[test]
    fn seeds_differ() {
        assert_ne!(checksum(1, b"kfm"), checksum(2, b"kfm"));
    }
}
