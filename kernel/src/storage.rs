//! Caller-owned storage.
//!
//! The kernel never allocates: every array it works on is carved out of a buffer the
//! caller lends (a `Vec` on the host, a `static` on a device). [`Carve`] hands out
//! consecutive, non-overlapping sub-slices and fails with [`Error::StorageTooSmall`]
//! instead of panicking. The lengths a layout takes come from `const fn`s
//! ([`crate::mesh::Mesh::storage_len`], [`crate::fluid::Fluid::storage_len`],
//! [`crate::image::storage`]), so a host sizes its buffers exactly and a device sizes its
//! statics at compile time.

use crate::error::{Error, Result};

/// Hands out consecutive sub-slices of one borrowed buffer.
pub struct Carve<'a, T> {
    rest: &'a mut [T],
    used: usize,
}

impl<'a, T> Carve<'a, T> {
    /// Starts carving `buf`.
    pub fn new(buf: &'a mut [T]) -> Self {
        Carve { rest: buf, used: 0 }
    }

    /// Takes the next `n` elements for the array called `what`.
    pub fn take(&mut self, n: usize, what: &'static str) -> Result<&'a mut [T]> {
        let rest = core::mem::take(&mut self.rest);
        if rest.len() < n {
            let got = rest.len();
            self.rest = rest;
            return Err(Error::StorageTooSmall {
                what,
                needed: self.used + n,
                got: self.used + got,
            });
        }
        let (head, tail) = rest.split_at_mut(n);
        self.rest = tail;
        self.used += n;
        Ok(head)
    }

    /// Elements handed out so far.
    pub fn used(&self) -> usize {
        self.used
    }

    /// Elements still available.
    pub fn remaining(&self) -> usize {
        self.rest.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn carve_and_overflow() {
        let mut buf = [0u32; 5];
        let mut c = Carve::new(&mut buf);
        let a = c.take(2, "a").unwrap();
        a[0] = 7;
        let b = c.take(3, "b").unwrap();
        b[2] = 9;
        assert_eq!(c.used(), 5);
        assert!(matches!(
            c.take(1, "c"),
            Err(Error::StorageTooSmall {
                needed: 6,
                got: 5,
                ..
            })
        ));
        assert_eq!(buf, [7, 0, 0, 0, 9]);
    }
}
