//! FNV-1a digests over the canonical bits of kernel state.
//!
//! The digest of a run's final state is the regression fingerprint: it is the same for
//! the same scene and scalar type on every target and in every build profile. `-0.0` is
//! hashed as `+0.0` (see [`Real::canonical_bits`]).

use crate::real::Real;

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;

/// A running 64-bit FNV-1a hash.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct Digest(u64);

impl Default for Digest {
    fn default() -> Self {
        Digest(FNV_OFFSET)
    }
}

impl Digest {
    /// A fresh digest.
    pub fn new() -> Self {
        Self::default()
    }

    /// Hashes raw bytes, in order.
    pub fn bytes(&mut self, b: &[u8]) -> &mut Self {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(FNV_PRIME);
        }
        self
    }

    /// Hashes a `u64` (little-endian bytes).
    pub fn u64(&mut self, x: u64) -> &mut Self {
        self.bytes(&x.to_le_bytes())
    }

    /// Hashes one real's canonical bits. `f32` values hash their 4 bytes, `f64` 8.
    pub fn real<R: Real>(&mut self, x: R) -> &mut Self {
        let b = x.canonical_bits().to_le_bytes();
        self.bytes(&b[..R::BYTES])
    }

    /// Hashes a slice of reals in index order.
    pub fn reals<R: Real>(&mut self, xs: &[R]) -> &mut Self {
        for &x in xs {
            self.real(x);
        }
        self
    }

    /// The hash value.
    pub fn value(&self) -> u64 {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_reference_values() {
        // Reference values of 64-bit FNV-1a (Fowler/Noll/Vo test suite).
        assert_eq!(Digest::new().value(), 0xcbf29ce484222325);
        assert_eq!(Digest::new().bytes(b"a").value(), 0xaf63dc4c8601ec8c);
        assert_eq!(Digest::new().bytes(b"foobar").value(), 0x85944171f73967e8);
    }

    #[test]
    fn negative_zero_hashes_as_zero() {
        assert_eq!(
            Digest::new().real(-0.0f64).value(),
            Digest::new().real(0.0f64).value()
        );
    }
}
