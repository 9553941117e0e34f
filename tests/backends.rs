//! Accuracy of the scalar backends against `f64`/`libm`.
//!
//! Evidence kind: reference values. Each function the physics uses is swept over the
//! range it sees in the solver (2001 fixed, log- or linearly spaced points: no
//! randomness) and the maximum error against the `f64` `libm` result of the *same rounded
//! input* is compared with the bound documented in `kernel/src/real.rs`. The measured
//! maxima are printed (`cargo test -p debrisflow-suite --test backends -- --nocapture`).

use debrisflow_kernel::real::{Fast32, Real};

/// Log-spaced sweep from `lo` to `hi` (both > 0), `n` points.
fn logspace(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| {
            let t = i as f64 / (n - 1) as f64;
            libm::exp(libm::log(lo) * (1.0 - t) + libm::log(hi) * t)
        })
        .collect()
}

/// Linear sweep.
fn linspace(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64)
        .collect()
}

/// Error norm of a sweep.
#[derive(Copy, Clone, PartialEq)]
enum Norm {
    /// max |got − exact| / |exact|
    Relative,
    /// max |got − exact| (for ln, which crosses zero)
    Absolute,
}

/// Maximum error of `f` in backend `R` against `reference` in f64, evaluated on the input
/// as rounded to `R` (so the error is the function's, not the input's).
fn max_err<R: Real>(
    xs: &[f64],
    f: impl Fn(R) -> R,
    reference: impl Fn(f64) -> f64,
    norm: Norm,
) -> f64 {
    xs.iter()
        .map(|&x| {
            let xr = R::from_f64(x);
            let exact = reference(xr.to_f64());
            let err = (f(xr).to_f64() - exact).abs();
            match norm {
                Norm::Relative => err / exact.abs(),
                Norm::Absolute => err,
            }
        })
        .fold(0.0, f64::max)
}

/// One function's sweep and its documented bounds per backend.
struct Case {
    name: &'static str,
    xs: Vec<f64>,
    norm: Norm,
    f32_bound: f64,
    fast_bound: f64,
}

impl Case {
    /// Measures f32 and fast32 against `reference`, asserts the bounds, prints the maxima.
    fn check(
        &self,
        f32f: impl Fn(f32) -> f32,
        fastf: impl Fn(Fast32) -> Fast32,
        reference: impl Fn(f64) -> f64 + Copy,
    ) {
        let e32 = max_err::<f32>(&self.xs, f32f, reference, self.norm);
        let efast = max_err::<Fast32>(&self.xs, fastf, reference, self.norm);
        let kind = if self.norm == Norm::Relative {
            "rel"
        } else {
            "abs"
        };
        println!(
            "{:<12} {kind}  f32 {e32:.2e} (bound {:.1e})  fast32 {efast:.2e} (bound {:.1e})",
            self.name, self.f32_bound, self.fast_bound
        );
        assert!(e32 <= self.f32_bound, "{}: f32 error {e32:e}", self.name);
        assert!(
            efast <= self.fast_bound,
            "{}: fast32 error {efast:e}",
            self.name
        );
    }
}

/// The f64 backend must be `libm` itself: zero error, bit for bit.
fn assert_f64_is_libm(xs: &[f64], f: impl Fn(f64) -> f64, reference: impl Fn(f64) -> f64) {
    for &x in xs {
        assert_eq!(f(x).to_bits(), reference(x).to_bits(), "at {x:e}");
    }
}

#[test]
fn sqrt_over_depths_and_speeds() {
    // Depths 1e-12 m … speeds² 1e6 (m/s)²: every argument √(gH) and vector norms see.
    let c = Case {
        name: "sqrt",
        xs: logspace(1e-12, 1e6, 2001),
        norm: Norm::Relative,
        f32_bound: 6.0e-8,
        fast_bound: 6.0e-8,
    };
    assert_f64_is_libm(&c.xs, Real::sqrt, libm::sqrt);
    c.check(Real::sqrt, Real::sqrt, libm::sqrt);
}

#[test]
fn exp_over_concentration_laws() {
    // β Cv up to 40.2 × 0.6 ≈ 24 (eqs 7-8); negative side for decays.
    let c = Case {
        name: "exp",
        xs: linspace(-30.0, 30.0, 2001),
        norm: Norm::Relative,
        f32_bound: 1.2e-7,
        fast_bound: 3.0e-3,
    };
    assert_f64_is_libm(&c.xs, Real::exp, libm::exp);
    c.check(Real::exp, Real::exp, libm::exp);
}

#[test]
fn powf_four_thirds_over_depths() {
    // H^(4/3) of the Manning term, depths 1e-9 m … 1e3 m. The reduced backends are
    // compared with the exponent rounded like theirs (4/3 in f32 is not 4/3 in f64), so
    // the error measured is the function's.
    let p = 4.0 / 3.0;
    let p32 = p as f32 as f64;
    let c = Case {
        name: "powf(h,4/3)",
        xs: logspace(1e-9, 1e3, 2001),
        norm: Norm::Relative,
        f32_bound: 1.2e-7,
        fast_bound: 0.2,
    };
    assert_f64_is_libm(&c.xs, |x| Real::powf(x, p), |x| libm::pow(x, p));
    c.check(
        |x| Real::powf(x, p as f32),
        |x| Real::powf(x, Fast32(p as f32)),
        move |x| libm::pow(x, p32),
    );
}

#[test]
fn cbrt_over_depths() {
    // H·cbrt(H) is how the Manning term computes H^(4/3).
    let c = Case {
        name: "cbrt",
        xs: logspace(1e-12, 1e3, 2001),
        norm: Norm::Relative,
        f32_bound: 1.2e-7,
        fast_bound: 5.0e-6,
    };
    assert_f64_is_libm(&c.xs, Real::cbrt, libm::cbrt);
    c.check(Real::cbrt, Real::cbrt, libm::cbrt);
}

#[test]
fn ln_over_restitutions_and_depths() {
    // ln e for restitutions e in (0, 1] and ln of depths down to 1e-9 m.
    let c = Case {
        name: "ln",
        xs: logspace(1e-9, 1.0, 2001),
        norm: Norm::Absolute,
        f32_bound: 2.0e-6,
        fast_bound: 0.15,
    };
    assert_f64_is_libm(&c.xs, Real::ln, libm::log);
    c.check(Real::ln, Real::ln, libm::log);
}
