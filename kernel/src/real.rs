//! The scalar layer: the one trait every kernel routine is generic over.
//!
//! Three backends, chosen by the caller at run time (the harness's `--precision`):
//!
//! | type     | storage | `+ − × ÷ √`            | `exp`, `ln`, `powf`, trig | `cbrt`            |
//! |----------|---------|------------------------|---------------------------|-------------------|
//! | `f64`    | 8 bytes | IEEE 754, √ via `libm` | `libm`                    | `libm`            |
//! | `f32`    | 4 bytes | IEEE 754, √ via `libm` | `libm`                    | `libm`            |
//! | [`Fast32`] (feature `fast-math`) | 4 bytes | IEEE 754, √ via `libm` | `micromath` | bit guess + 2 Newton steps |
//!
//! Every transcendental goes through an explicit `libm` (or `micromath`) call, never an
//! inherent method whose result could come from the platform's C library, so results do
//! not depend on the target. Arithmetic is plain IEEE 754 (Rust never contracts `a*b+c`
//! into an FMA and never reassociates), so the bits do not depend on the build profile.
//! Square root is a basic IEEE operation, correctly rounded in every backend (micromath's
//! approximation is 6 % off, which would put 3 % on every wave speed).
//!
//! Measured error against `f64`/`libm` (maximum over the sweeps of `tests/backends.rs`,
//! which asserts the bounds in brackets; `f64` is `libm` bit for bit):
//!
//! | function | domain swept | norm | `f32` | `Fast32` |
//! |---|---|---|---|---|
//! | `sqrt` | 1e-12 … 1e6 | relative | 5.7e-8 [6e-8] | 5.7e-8 [6e-8] |
//! | `exp` | −30 … 30 | relative | 6.3e-8 [1.2e-7] | 2.4e-3 [3e-3] |
//! | `powf(h, 4/3)` | 1e-9 … 1e3 | relative | 6.3e-8 [1.2e-7] | 1.5e-1 [0.2] |
//! | `cbrt` | 1e-12 … 1e3 | relative | 5.9e-8 [1.2e-7] | 1.7e-6 [5e-6] |
//! | `ln` | 1e-9 … 1 | absolute | 9.7e-7 [2e-6] | 1.2e-1 [0.15] |
//!
//! micromath's `ln` and `powf` are crude; the solver therefore computes `H^{4/3}` as
//! `H · cbrt(H)` and derives parameters that need `ln` (restitution → damping) once, in
//! `f64`, before converting them to the run's precision.

use core::fmt::Debug;
use core::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// A real number type the kernel can compute in.
///
/// Kept deliberately small: the operations the physics uses, each with its backend's
/// accuracy documented in the module table. Implemented for `f64`, `f32` and (with the
/// `fast-math` feature) [`Fast32`].
pub trait Real:
    Copy
    + Default
    + Debug
    + PartialEq
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
    + num_traits::Zero
    + num_traits::One
    + nalgebra::Scalar
    + 'static
{
    /// Short name used in logs, `summary.csv` and `--precision`.
    const NAME: &'static str;
    /// Storage size in bytes.
    const BYTES: usize;
    /// Additive identity.
    const ZERO: Self;
    /// Multiplicative identity.
    const ONE: Self;
    /// Machine epsilon.
    const EPSILON: Self;
    /// Largest finite value.
    const MAX: Self;
    /// Smallest positive normal value.
    const MIN_POSITIVE: Self;

    /// Conversion from `f64` (round to nearest).
    fn from_f64(x: f64) -> Self;
    /// Conversion to `f64` (exact).
    fn to_f64(self) -> f64;
    /// Square root.
    fn sqrt(self) -> Self;
    /// Natural exponential.
    fn exp(self) -> Self;
    /// Natural logarithm.
    fn ln(self) -> Self;
    /// `self` raised to `p` (for `self > 0`).
    fn powf(self, p: Self) -> Self;
    /// Cube root.
    fn cbrt(self) -> Self;
    /// Sine.
    fn sin(self) -> Self;
    /// Cosine.
    fn cos(self) -> Self;
    /// Four-quadrant arctangent of `self / x`.
    fn atan2(self, x: Self) -> Self;
    /// Absolute value (exact in every backend).
    fn abs(self) -> Self;
    /// Whether the value is neither infinite nor NaN.
    fn is_finite(self) -> bool;
    /// Raw bit pattern widened to 64 bits, with `-0.0` canonicalised to `+0.0`, so that
    /// digests and golden files do not depend on the sign of a zero.
    fn canonical_bits(self) -> u64;

    /// Conversion from a count.
    #[inline]
    fn from_usize(n: usize) -> Self {
        Self::from_f64(n as f64)
    }
    /// The smaller of two values (the first if they compare equal or either is NaN).
    #[inline]
    fn min(self, o: Self) -> Self {
        if o < self {
            o
        } else {
            self
        }
    }
    /// The larger of two values (the first if they compare equal or either is NaN).
    #[inline]
    fn max(self, o: Self) -> Self {
        if o > self {
            o
        } else {
            self
        }
    }
    /// `x * x`.
    #[inline]
    fn sq(self) -> Self {
        self * self
    }
    /// `self.min(hi).max(lo)`.
    #[inline]
    fn clamp_to(self, lo: Self, hi: Self) -> Self {
        self.min(hi).max(lo)
    }
}

impl Real for f64 {
    const NAME: &'static str = "f64";
    const BYTES: usize = 8;
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const EPSILON: Self = f64::EPSILON;
    const MAX: Self = f64::MAX;
    const MIN_POSITIVE: Self = f64::MIN_POSITIVE;
    #[inline]
    fn from_f64(x: f64) -> Self {
        x
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline]
    fn sqrt(self) -> Self {
        libm::sqrt(self)
    }
    #[inline]
    fn exp(self) -> Self {
        libm::exp(self)
    }
    #[inline]
    fn ln(self) -> Self {
        libm::log(self)
    }
    #[inline]
    fn powf(self, p: Self) -> Self {
        libm::pow(self, p)
    }
    #[inline]
    fn cbrt(self) -> Self {
        libm::cbrt(self)
    }
    #[inline]
    fn sin(self) -> Self {
        libm::sin(self)
    }
    #[inline]
    fn cos(self) -> Self {
        libm::cos(self)
    }
    #[inline]
    fn atan2(self, x: Self) -> Self {
        libm::atan2(self, x)
    }
    #[inline]
    fn abs(self) -> Self {
        libm::fabs(self)
    }
    #[inline]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline]
    fn canonical_bits(self) -> u64 {
        if self == 0.0 {
            0
        } else {
            self.to_bits()
        }
    }
}

impl Real for f32 {
    const NAME: &'static str = "f32";
    const BYTES: usize = 4;
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const EPSILON: Self = f32::EPSILON;
    const MAX: Self = f32::MAX;
    const MIN_POSITIVE: Self = f32::MIN_POSITIVE;
    #[inline]
    fn from_f64(x: f64) -> Self {
        x as f32
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline]
    fn sqrt(self) -> Self {
        libm::sqrtf(self)
    }
    #[inline]
    fn exp(self) -> Self {
        libm::expf(self)
    }
    #[inline]
    fn ln(self) -> Self {
        libm::logf(self)
    }
    #[inline]
    fn powf(self, p: Self) -> Self {
        libm::powf(self, p)
    }
    #[inline]
    fn cbrt(self) -> Self {
        libm::cbrtf(self)
    }
    #[inline]
    fn sin(self) -> Self {
        libm::sinf(self)
    }
    #[inline]
    fn cos(self) -> Self {
        libm::cosf(self)
    }
    #[inline]
    fn atan2(self, x: Self) -> Self {
        libm::atan2f(self, x)
    }
    #[inline]
    fn abs(self) -> Self {
        libm::fabsf(self)
    }
    #[inline]
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
    #[inline]
    fn canonical_bits(self) -> u64 {
        if self == 0.0 {
            0
        } else {
            self.to_bits() as u64
        }
    }
}

#[cfg(feature = "fast-math")]
pub use fast::Fast32;

#[cfg(feature = "fast-math")]
mod fast {
    use super::Real;
    use core::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};
    use micromath::F32Ext;

    /// Single precision with `micromath`'s approximate transcendentals.
    ///
    /// Arithmetic is IEEE `f32`; `sqrt`, `exp`, `ln`, `powf`, `cbrt` and the trigonometric
    /// functions are `micromath`'s small, branch-light approximations (see the module table
    /// for their measured error). Deterministic like the other backends: the approximations
    /// are pure `f32` arithmetic and bit manipulation.
    #[derive(Copy, Clone, Default, Debug, PartialEq, PartialOrd)]
    #[repr(transparent)]
    pub struct Fast32(pub f32);

    macro_rules! binop {
        ($tr:ident, $f:ident, $tra:ident, $fa:ident, $op:tt) => {
            impl $tr for Fast32 {
                type Output = Fast32;
                #[inline]
                fn $f(self, o: Fast32) -> Fast32 {
                    Fast32(self.0 $op o.0)
                }
            }
            impl $tra for Fast32 {
                #[inline]
                fn $fa(&mut self, o: Fast32) {
                    self.0 = self.0 $op o.0;
                }
            }
        };
    }
    binop!(Add, add, AddAssign, add_assign, +);
    binop!(Sub, sub, SubAssign, sub_assign, -);
    binop!(Mul, mul, MulAssign, mul_assign, *);
    binop!(Div, div, DivAssign, div_assign, /);

    impl Neg for Fast32 {
        type Output = Fast32;
        #[inline]
        fn neg(self) -> Fast32 {
            Fast32(-self.0)
        }
    }
    impl num_traits::Zero for Fast32 {
        #[inline]
        fn zero() -> Self {
            Fast32(0.0)
        }
        #[inline]
        fn is_zero(&self) -> bool {
            self.0 == 0.0
        }
    }
    impl num_traits::One for Fast32 {
        #[inline]
        fn one() -> Self {
            Fast32(1.0)
        }
    }

    impl Real for Fast32 {
        const NAME: &'static str = "fast32";
        const BYTES: usize = 4;
        const ZERO: Self = Fast32(0.0);
        const ONE: Self = Fast32(1.0);
        const EPSILON: Self = Fast32(f32::EPSILON);
        const MAX: Self = Fast32(f32::MAX);
        const MIN_POSITIVE: Self = Fast32(f32::MIN_POSITIVE);
        #[inline]
        fn from_f64(x: f64) -> Self {
            Fast32(x as f32)
        }
        #[inline]
        fn to_f64(self) -> f64 {
            self.0 as f64
        }
        #[inline]
        fn sqrt(self) -> Self {
            // Square root is a basic IEEE operation (one instruction on a Cortex-M4F), not a
            // transcendental: micromath's approximation is 6 % off, which would put a 3 %
            // error on every wave speed. Correctly rounded here, as in `f32`.
            Fast32(libm::sqrtf(self.0))
        }
        #[inline]
        fn exp(self) -> Self {
            Fast32(F32Ext::exp(self.0))
        }
        #[inline]
        fn ln(self) -> Self {
            Fast32(F32Ext::ln(self.0))
        }
        #[inline]
        fn powf(self, p: Self) -> Self {
            Fast32(F32Ext::powf(self.0, p.0))
        }
        #[inline]
        fn cbrt(self) -> Self {
            // micromath has no cube root, and its powf(x, 1/3) is 4 % off. A bit-level
            // first guess (exponent divided by three) refined by two Newton steps
            // y ← y − (y³ − x)/(3y²): plain f32 arithmetic, deterministic, ~1e-5.
            let x = self.0;
            if x == 0.0 || !x.is_finite() {
                return self;
            }
            let a = libm::fabsf(x);
            let mut y = f32::from_bits(a.to_bits() / 3 + 709_921_077);
            y = y - (y * y * y - a) / (3.0 * y * y);
            y = y - (y * y * y - a) / (3.0 * y * y);
            Fast32(if x < 0.0 { -y } else { y })
        }
        #[inline]
        fn sin(self) -> Self {
            Fast32(F32Ext::sin(self.0))
        }
        #[inline]
        fn cos(self) -> Self {
            Fast32(F32Ext::cos(self.0))
        }
        #[inline]
        fn atan2(self, x: Self) -> Self {
            Fast32(F32Ext::atan2(self.0, x.0))
        }
        #[inline]
        fn abs(self) -> Self {
            Fast32(libm::fabsf(self.0))
        }
        #[inline]
        fn is_finite(self) -> bool {
            self.0.is_finite()
        }
        #[inline]
        fn canonical_bits(self) -> u64 {
            self.0.canonical_bits()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn canonical_zero() {
        assert_eq!((-0.0f64).canonical_bits(), 0.0f64.canonical_bits());
        assert_eq!((-0.0f32).canonical_bits(), 0.0f32.canonical_bits());
        assert_ne!(1.0f64.canonical_bits(), 0);
    }

    #[test]
    fn min_max_order() {
        assert_eq!(Real::min(1.0f64, 2.0), 1.0);
        assert_eq!(Real::max(1.0f64, 2.0), 2.0);
        assert_eq!(3.0f32.clamp_to(0.0, 1.0), 1.0);
    }
}
