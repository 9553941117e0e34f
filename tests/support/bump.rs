//! Steady frictionless flow over a bump (the Delestre et al. 2013 SWASHES cases): a
//! channel of 25 m with the bed z_b = 0.2 − 0.05 (x − 10)² for 8 < x < 12 (0 elsewhere)
//! and a constant unit discharge q. The exact depth follows from mass (q constant) and
//! Bernoulli, `q²/(2 g h²) + h + z_b = E`, on each smooth part, and the position of a
//! stationary jump from Rankine–Hugoniot (equal momentum flux `q²/h + g h²/2` on both
//! sides). Every root is found by bisection.

/// Bed elevation of the bump, m.
pub fn bump_bed(x: f64) -> f64 {
    if x > 8.0 && x < 12.0 {
        0.2 - 0.05 * (x - 10.0) * (x - 10.0)
    } else {
        0.0
    }
}

/// Critical depth (q²/g)^{1/3}, m.
pub fn critical_depth(q: f64, g: f64) -> f64 {
    (q * q / g).cbrt()
}

/// Specific energy q²/(2 g h²) + h, m.
pub fn energy(h: f64, q: f64, g: f64) -> f64 {
    q * q / (2.0 * g * h * h) + h
}

/// Momentum flux per unit width q²/h + g h²/2, m³/s².
pub fn momentum_flux(h: f64, q: f64, g: f64) -> f64 {
    q * q / h + 0.5 * g * h * h
}

/// Bisection for the root of `f` in `[a, b]` (f(a), f(b) of opposite signs), 200 halvings
/// or until the bracket stops shrinking.
pub fn bisect(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let fa = f(a);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if m == a || m == b {
            break;
        }
        if (f(m) > 0.0) == (fa > 0.0) {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

/// The depth with specific energy `e` (> the critical energy) on the subcritical
/// (`sub = true`, h > h_c) or supercritical branch, m.
pub fn depth_at_energy(e: f64, q: f64, g: f64, sub: bool) -> f64 {
    let hc = critical_depth(q, g);
    let f = |h: f64| energy(h, q, g) - e;
    if f(hc) >= 0.0 {
        return hc;
    }
    if sub {
        bisect(f, hc, e.max(hc) + 1.0)
    } else {
        let mut lo = hc;
        while f(lo) < 0.0 {
            lo *= 0.5;
        }
        bisect(f, lo, hc)
    }
}

/// The three cases of the benchmark.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum BumpCase {
    /// q = 4.42 m²/s, downstream depth 2 m: subcritical everywhere.
    Subcritical,
    /// q = 1.53 m²/s: critical at the crest, supercritical downstream, no jump.
    Transcritical,
    /// q = 0.18 m²/s, downstream depth 0.33 m: critical at the crest, a jump on the
    /// lee side.
    Jump,
}

impl BumpCase {
    /// Unit discharge q, m²/s.
    pub fn q(self) -> f64 {
        match self {
            BumpCase::Subcritical => 4.42,
            BumpCase::Transcritical => 1.53,
            BumpCase::Jump => 0.18,
        }
    }

    /// Downstream depth of the cases that prescribe it, m.
    pub fn h_out(self) -> Option<f64> {
        match self {
            BumpCase::Subcritical => Some(2.0),
            BumpCase::Transcritical => None,
            BumpCase::Jump => Some(0.33),
        }
    }

    /// Position of the stationary jump, m (`Jump` only): [`jump_position`] with the
    /// case's downstream depth.
    pub fn jump_x(self, g: f64) -> Option<f64> {
        if self != BumpCase::Jump {
            return None;
        }
        Some(jump_position(self.q(), self.h_out()?, g))
    }

    /// Exact depth at `x`, m.
    pub fn depth(self, x: f64, g: f64) -> f64 {
        let q = self.q();
        let z = bump_bed(x);
        match self {
            BumpCase::Subcritical => {
                let e = energy(2.0, q, g);
                depth_at_energy(e - z, q, g, true)
            }
            BumpCase::Transcritical => transcritical_depth(x, q, None, g),
            BumpCase::Jump => transcritical_depth(x, q, self.h_out(), g),
        }
    }
}

/// Position of the stationary jump of unit discharge `q` with the downstream depth
/// `h_out`, m: where the supercritical depth of the upstream energy (critical at the
/// crest) and the subcritical depth of the downstream energy have equal momentum flux,
/// between the crest and the end of the bump.
pub fn jump_position(q: f64, h_out: f64, g: f64) -> f64 {
    let e_up = 1.5 * critical_depth(q, g) + 0.2;
    let e_down = energy(h_out, q, g);
    let f = |x: f64| {
        let z = bump_bed(x);
        if e_down - z <= 1.5 * critical_depth(q, g) {
            // No subcritical state of the downstream energy here (too near the
            // crest): the jump lies further down, where the supercritical side
            // still has the larger momentum flux.
            return 1.0;
        }
        let h1 = depth_at_energy(e_up - z, q, g, false);
        let h2 = depth_at_energy(e_down - z, q, g, true);
        momentum_flux(h1, q, g) - momentum_flux(h2, q, g)
    };
    bisect(f, 10.0 + 1e-9, 12.0 - 1e-9)
}

/// Exact depth at `x`, m, of the flow critical at the crest: subcritical upstream,
/// supercritical downstream of the crest, and, with a downstream depth `h_out`, m,
/// subcritical again behind the jump at [`jump_position`].
pub fn transcritical_depth(x: f64, q: f64, h_out: Option<f64>, g: f64) -> f64 {
    let z = bump_bed(x);
    let e_up = 1.5 * critical_depth(q, g) + 0.2;
    if x <= 10.0 {
        return depth_at_energy(e_up - z, q, g, true);
    }
    match h_out {
        Some(hd) if x >= jump_position(q, hd, g) => {
            depth_at_energy(energy(hd, q, g) - z, q, g, true)
        }
        _ => depth_at_energy(e_up - z, q, g, false),
    }
}
