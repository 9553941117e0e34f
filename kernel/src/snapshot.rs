//! Snapshots of the kernel's mutable state, for checkpoint/restart.
//!
//! Each kernel struct that carries state from one step to the next implements [`Snapshot`]
//! next to its definition: one method, [`Snapshot::snapshot`], that hands every such field to
//! a [`StateAccess`], one line per field. The same method saves ([`Save`] reads the
//! fields and writes their bytes) and restores ([`Load`] reads the bytes and writes the
//! fields), so the two directions cannot disagree on the order or the set of fields. A
//! new field of a struct is one more line in its `snapshot` method.
//!
//! What is *not* in a snapshot is what the struct rebuilds from its parameters and mesh
//! at construction (a restore happens into a freshly built struct of the same scene), and
//! scratch that every step overwrites before reading it.
//!
//! # Encoding
//! Little-endian; a real is its exact bits in `R::BYTES` bytes (`-0.0` kept: unlike a
//! digest, a snapshot must restore the very bits), a word 4 bytes, a `u64` or `f64` 8.
//! There are no field names or lengths in the stream: the layout is the scene's, and the
//! caller (the harness) frames the stream with a version, a scene fingerprint and a
//! checksum.
//!
//! # Hostile input
//! A restore validates as it reads: a stream that ends early or holds a count, index or
//! code outside its field's range is an [`Error::BadSnapshot`] naming the field and the
//! byte offset, never a panic. A struct whose state was refused is left partly
//! overwritten: the caller discards it.

use crate::error::{Error, Result};
use crate::real::Real;

/// Visits the fields of a [`Snapshot`]: saves them or restores them.
pub trait StateAccess {
    /// Whether the access writes into the state (a restore).
    fn restoring(&self) -> bool;
    /// The reals of `x`, exactly.
    fn reals<R: Real>(&mut self, what: &'static str, x: &mut [R]) -> Result<()>;
    /// The words of `x`, unchecked (see [`StateAccess::words`]).
    fn raw_words(&mut self, what: &'static str, x: &mut [u32]) -> Result<()>;
    /// A `u64`.
    fn u64(&mut self, what: &'static str, x: &mut u64) -> Result<()>;
    /// The byte offset reached in the stream (for error messages).
    fn offset(&self) -> usize;

    /// The words of `x`, each below `bound` (an index into an array of that length, or a
    /// code with `bound` values); a restored word at or above it is refused.
    fn words(&mut self, what: &'static str, x: &mut [u32], bound: u32) -> Result<()> {
        self.raw_words(what, x)?;
        if self.restoring() && x.iter().any(|&w| w >= bound) {
            return Err(self.refuse(what));
        }
        Ok(())
    }
    /// One real.
    fn real<R: Real>(&mut self, what: &'static str, x: &mut R) -> Result<()> {
        self.reals(what, core::slice::from_mut(x))
    }
    /// An `f64`, exactly.
    fn f64(&mut self, what: &'static str, x: &mut f64) -> Result<()> {
        let mut bits = x.to_bits();
        self.u64(what, &mut bits)?;
        *x = f64::from_bits(bits);
        Ok(())
    }
    /// A count or length of at most `max`.
    fn count(&mut self, what: &'static str, x: &mut usize, max: usize) -> Result<()> {
        let mut v = *x as u64;
        self.u64(what, &mut v)?;
        if v > max as u64 {
            return Err(self.refuse(what));
        }
        *x = v as usize;
        Ok(())
    }
    /// A flag (one word, 0 or 1).
    fn flag(&mut self, what: &'static str, x: &mut bool) -> Result<()> {
        let mut w = [u32::from(*x)];
        self.words(what, &mut w, 2)?;
        *x = w[0] == 1;
        Ok(())
    }
    /// An optional real: a flag, then the value (0 when absent).
    fn opt_real<R: Real>(&mut self, what: &'static str, x: &mut Option<R>) -> Result<()> {
        let mut some = x.is_some();
        let mut v = x.unwrap_or(R::ZERO);
        self.flag(what, &mut some)?;
        self.real(what, &mut v)?;
        *x = some.then_some(v);
        Ok(())
    }
    /// The error for field `what` at the current offset.
    fn refuse(&self, what: &'static str) -> Error {
        Error::BadSnapshot {
            what,
            offset: self.offset(),
        }
    }
}

/// State carried from one step to the next, saved and restored field by field.
pub trait Snapshot {
    /// Hands every field of the state to `a`, in a fixed order (see the module doc).
    fn snapshot<A: StateAccess>(&mut self, a: &mut A) -> Result<()>;
}

/// The bytes of a real: its exact bits, `R::BYTES` of them used.
fn real_bits<R: Real>(x: R) -> u64 {
    if R::BYTES == 4 {
        // Every 4-byte backend is an f32 underneath: to_f64 is exact, so is the way back.
        u64::from((x.to_f64() as f32).to_bits())
    } else {
        x.to_f64().to_bits()
    }
}

fn real_from_bits<R: Real>(b: u64) -> R {
    if R::BYTES == 4 {
        R::from_f64(f64::from(f32::from_bits(b as u32)))
    } else {
        R::from_f64(f64::from_bits(b))
    }
}

/// Saves a state: hands its bytes, in order, to `sink`.
pub struct Save<F: FnMut(&[u8])> {
    sink: F,
    written: usize,
}

impl<F: FnMut(&[u8])> Save<F> {
    /// A saver writing into `sink`.
    pub fn new(sink: F) -> Self {
        Save { sink, written: 0 }
    }
    /// Bytes written so far.
    pub fn written(&self) -> usize {
        self.written
    }
    fn put(&mut self, b: &[u8]) {
        (self.sink)(b);
        self.written += b.len();
    }
}

impl<F: FnMut(&[u8])> StateAccess for Save<F> {
    fn restoring(&self) -> bool {
        false
    }
    fn reals<R: Real>(&mut self, _what: &'static str, x: &mut [R]) -> Result<()> {
        for &v in x.iter() {
            let b = real_bits(v).to_le_bytes();
            self.put(&b[..R::BYTES]);
        }
        Ok(())
    }
    fn raw_words(&mut self, _what: &'static str, x: &mut [u32]) -> Result<()> {
        for &w in x.iter() {
            self.put(&w.to_le_bytes());
        }
        Ok(())
    }
    fn u64(&mut self, _what: &'static str, x: &mut u64) -> Result<()> {
        self.put(&x.to_le_bytes());
        Ok(())
    }
    fn offset(&self) -> usize {
        self.written
    }
}

/// Restores a state from the bytes a [`Save`] wrote.
pub struct Load<'b> {
    bytes: &'b [u8],
    at: usize,
}

impl<'b> Load<'b> {
    /// A loader reading `bytes` from the start.
    pub fn new(bytes: &'b [u8]) -> Self {
        Load { bytes, at: 0 }
    }
    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.bytes.len() - self.at
    }
    /// Fails unless every byte was read (a longer stream is of another layout).
    pub fn finish(&self) -> Result<()> {
        if self.remaining() != 0 {
            return Err(self.refuse("bytes after the end of the state"));
        }
        Ok(())
    }
    fn take(&mut self, what: &'static str, n: usize) -> Result<&'b [u8]> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let Some(end) = end else {
            return Err(self.refuse(what));
        };
        let b = self.bytes.get(self.at..end).ok_or(self.refuse(what))?;
        self.at = end;
        Ok(b)
    }
    fn take_le(&mut self, what: &'static str, n: usize) -> Result<u64> {
        let b = self.take(what, n)?;
        let mut w = [0u8; 8];
        for (d, s) in w.iter_mut().zip(b) {
            *d = *s;
        }
        Ok(u64::from_le_bytes(w))
    }
}

impl StateAccess for Load<'_> {
    fn restoring(&self) -> bool {
        true
    }
    fn reals<R: Real>(&mut self, what: &'static str, x: &mut [R]) -> Result<()> {
        for v in x.iter_mut() {
            *v = real_from_bits(self.take_le(what, R::BYTES)?);
        }
        Ok(())
    }
    fn raw_words(&mut self, what: &'static str, x: &mut [u32]) -> Result<()> {
        for w in x.iter_mut() {
            *w = self.take_le(what, 4)? as u32;
        }
        Ok(())
    }
    fn u64(&mut self, what: &'static str, x: &mut u64) -> Result<()> {
        *x = self.take_le(what, 8)?;
        Ok(())
    }
    fn offset(&self) -> usize {
        self.at
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::vec::Vec;

    struct Sample {
        a: [f32; 3],
        b: [f64; 2],
        idx: [u32; 2],
        n: usize,
        on: bool,
        next: Option<f64>,
    }

    impl Snapshot for Sample {
        fn snapshot<A: StateAccess>(&mut self, a: &mut A) -> Result<()> {
            a.reals("a", &mut self.a)?;
            a.reals("b", &mut self.b)?;
            a.words("idx", &mut self.idx, 5)?;
            a.count("n", &mut self.n, 10)?;
            a.flag("on", &mut self.on)?;
            a.opt_real("next", &mut self.next)
        }
    }

    fn sample() -> Sample {
        Sample {
            a: [-0.0, 1.5e-39, f32::INFINITY],
            b: [-0.0, 0.1],
            idx: [4, 0],
            n: 7,
            on: true,
            next: Some(-2.5),
        }
    }

    fn zero() -> Sample {
        Sample {
            a: [0.0; 3],
            b: [0.0; 2],
            idx: [0; 2],
            n: 0,
            on: false,
            next: None,
        }
    }

    fn save(s: &mut Sample) -> Vec<u8> {
        let mut out = Vec::new();
        s.snapshot(&mut Save::new(|b: &[u8]| out.extend_from_slice(b)))
            .unwrap();
        out
    }

    /// Norm: exact bits. A restore gives back every bit, `-0.0` and subnormals included,
    /// and consumes exactly what the save wrote.
    #[test]
    fn round_trip_is_exact() {
        let bytes = save(&mut sample());
        assert_eq!(bytes.len(), 3 * 4 + 2 * 8 + 2 * 4 + 8 + 4 + 4 + 8);
        let mut back = zero();
        let mut load = Load::new(&bytes);
        back.snapshot(&mut load).unwrap();
        load.finish().unwrap();
        assert_eq!(save(&mut back), bytes);
        assert!(back.a[0].is_sign_negative() && back.b[0].is_sign_negative());
        assert_eq!(back.next, Some(-2.5));
    }

    /// A short stream, an index out of range, a bad flag and a count over its maximum are
    /// refused with the field's name; trailing bytes fail `finish`.
    #[test]
    fn hostile_streams_are_refused() {
        let bytes = save(&mut sample());
        let what = |b: &[u8]| match zero().snapshot(&mut Load::new(b)) {
            Err(Error::BadSnapshot { what, .. }) => what,
            other => panic!("{other:?}"),
        };
        assert_eq!(what(&bytes[..bytes.len() - 1]), "next");
        let mut bad = bytes.clone();
        bad[28] = 5;
        assert_eq!(what(&bad), "idx");
        let mut bad = bytes.clone();
        bad[36] = 11;
        assert_eq!(what(&bad), "n");
        let mut bad = bytes.clone();
        bad[44] = 2;
        assert_eq!(what(&bad), "on");
        let mut long = bytes.clone();
        long.push(0);
        let mut load = Load::new(&long);
        zero().snapshot(&mut load).unwrap();
        assert!(load.finish().is_err());
    }
}
