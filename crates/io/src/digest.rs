//! The content hash that pairs outputs written together.

/// The BLAKE3 hash of `bytes`, lower-case hex (64 characters).
///
/// A fit report records it for its mesh (`mesh_blake3`), so a report and a
/// mesh from different runs (a run killed between two renames of a
/// [`crate::Transaction`]) disagree. BLAKE3 rather than sha256: the same
/// strength, and on CPUs without SHA extensions about 20× cheaper (sha256 of
/// a textured glb cost more than the fit itself). Python checks it with the
/// `blake3` package: `blake3.blake3(data).hexdigest()`.
#[must_use]
pub fn content_hash(bytes: &[u8]) -> String {
    blake3::hash(bytes).to_hex().to_string()
}

/// [`content_hash`] of the concatenation of `parts`, without joining them.
#[must_use]
pub fn content_hash_of_parts(parts: &[&[u8]]) -> String {
    let mut hasher = blake3::Hasher::new();
    for p in parts {
        hasher.update(p);
    }
    hasher.finalize().to_hex().to_string()
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_hash_is_blake3s_published_vector() {
        // BLAKE3's test vector for the empty input.
        assert_eq!(
            super::content_hash(b""),
            "af1349b9f5f9a1a6a0404dea36dcc9499bcb25c9adc112b7cc9a93cae41f3262"
        );
        assert_ne!(super::content_hash(b"a"), super::content_hash(b"b"));
    }

    #[test]
    fn the_hash_of_parts_is_the_hash_of_their_concatenation() {
        let whole: Vec<u8> = (0..5000u32).map(|i| (i * 7 % 251) as u8).collect();
        for cut in [0, 1, 1023, 1024, 1025, 4999, 5000] {
            let (a, b) = whole.split_at(cut);
            assert_eq!(
                super::content_hash_of_parts(&[a, b]),
                super::content_hash(&whole),
                "cut at {cut}"
            );
        }
        assert_eq!(super::content_hash_of_parts(&[]), super::content_hash(b""));
    }
}
