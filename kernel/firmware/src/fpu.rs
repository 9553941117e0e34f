//! Single precision on the Cortex-M4F's FPU, square root included.
//!
//! The kernel computes `f32` square roots with `libm::sqrtf`, an integer routine of about
//! 45 instructions on this core: the kernel forbids `unsafe`, and the stable `core` has no
//! safe call that lowers to the FPU's `VSQRT.F32`. [`Fpu32`] is `f32` with its square root
//! taken by that one instruction. IEEE 754 square root is correctly rounded, in `libm` as
//! in the FPU (round to nearest, the reset state of FPSCR, no flush to zero), so every
//! result is the same bits as `f32`'s: the digest the firmware prints is the host's.
//! Everything else is `f32`'s own [`Real`] implementation.

use core::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};
use debrisflow_kernel::real::Real;

/// `f32` whose square root is the FPU's `VSQRT.F32`.
#[derive(Copy, Clone, Default, Debug, PartialEq, PartialOrd)]
#[repr(transparent)]
pub struct Fpu32(pub f32);

// `√x` for the hard-float ABI (argument and result in s0): VSQRT.F32 and return. A
// function of its own because inline assembly cannot name the FPU's registers on this
// target (rustc's `sreg` class asks for `vfp2`, which implies double precision).
core::arch::global_asm!(
    ".section .text.fpu_sqrtf,\"ax\",%progbits",
    ".global fpu_sqrtf",
    ".type fpu_sqrtf,%function",
    ".thumb_func",
    "fpu_sqrtf:",
    "vsqrt.f32 s0, s0",
    "bx lr",
    ".size fpu_sqrtf, . - fpu_sqrtf",
);

extern "C" {
    fn fpu_sqrtf(x: f32) -> f32;
}

/// `√x`, correctly rounded, by the FPU (three instructions with the call).
#[inline(always)]
fn vsqrt(x: f32) -> f32 {
    // SAFETY: `fpu_sqrtf` follows the AAPCS-VFP calling convention (x in s0, result in
    // s0), touches no memory and no register but s0.
    unsafe { fpu_sqrtf(x) }
}

macro_rules! binop {
    ($tr:ident, $f:ident, $tra:ident, $fa:ident, $op:tt) => {
        impl $tr for Fpu32 {
            type Output = Fpu32;
            #[inline(always)]
            fn $f(self, o: Fpu32) -> Fpu32 {
                Fpu32(self.0 $op o.0)
            }
        }
        impl $tra for Fpu32 {
            #[inline(always)]
            fn $fa(&mut self, o: Fpu32) {
                self.0 = self.0 $op o.0;
            }
        }
    };
}
binop!(Add, add, AddAssign, add_assign, +);
binop!(Sub, sub, SubAssign, sub_assign, -);
binop!(Mul, mul, MulAssign, mul_assign, *);
binop!(Div, div, DivAssign, div_assign, /);

impl Neg for Fpu32 {
    type Output = Fpu32;
    #[inline(always)]
    fn neg(self) -> Fpu32 {
        Fpu32(-self.0)
    }
}

impl num_traits::Zero for Fpu32 {
    #[inline]
    fn zero() -> Self {
        Fpu32(0.0)
    }
    #[inline]
    fn is_zero(&self) -> bool {
        self.0 == 0.0
    }
}

impl num_traits::One for Fpu32 {
    #[inline]
    fn one() -> Self {
        Fpu32(1.0)
    }
}

impl Real for Fpu32 {
    const NAME: &'static str = <f32 as Real>::NAME;
    const BYTES: usize = <f32 as Real>::BYTES;
    const ZERO: Self = Fpu32(0.0);
    const ONE: Self = Fpu32(1.0);
    const EPSILON: Self = Fpu32(f32::EPSILON);
    const MAX: Self = Fpu32(f32::MAX);
    const MIN_POSITIVE: Self = Fpu32(f32::MIN_POSITIVE);
    #[inline]
    fn from_f64(x: f64) -> Self {
        Fpu32(<f32 as Real>::from_f64(x))
    }
    #[inline]
    fn to_f64(self) -> f64 {
        self.0.to_f64()
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        Fpu32(vsqrt(self.0))
    }
    #[inline]
    fn exp(self) -> Self {
        Fpu32(self.0.exp())
    }
    #[inline]
    fn ln(self) -> Self {
        Fpu32(self.0.ln())
    }
    #[inline]
    fn powf(self, p: Self) -> Self {
        Fpu32(self.0.powf(p.0))
    }
    #[inline]
    fn cbrt(self) -> Self {
        Fpu32(self.0.cbrt())
    }
    #[inline]
    fn sin(self) -> Self {
        Fpu32(self.0.sin())
    }
    #[inline]
    fn cos(self) -> Self {
        Fpu32(self.0.cos())
    }
    #[inline]
    fn atan2(self, x: Self) -> Self {
        Fpu32(self.0.atan2(x.0))
    }
    #[inline]
    fn abs(self) -> Self {
        Fpu32(Real::abs(self.0))
    }
    #[inline]
    fn is_finite(self) -> bool {
        Real::is_finite(self.0)
    }
    #[inline]
    fn canonical_bits(self) -> u64 {
        self.0.canonical_bits()
    }
}
