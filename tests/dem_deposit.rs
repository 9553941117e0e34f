//! Deposits: enduring particle–particle contacts solved implicitly, and sleeping deposits
//! woken by the flow (kernel `dem::deposit`, docs/numerics.md §5.5). Kind of evidence:
//! **exact static solution** (the overlaps of a large boulder resting on a small one on
//! the bed, from the floored springs), **agreement of the implicit and the resolved
//! treatments** (the same pair, and a settled pile, with impacts resolved at every
//! speed: `impact_speed = 0`) and **behaviour** (a resting deposit wakes, as one, in the
//! fluid step in which the rising flow's drag passes the wake threshold, and then moves).

use debrisflow_kernel::dem::{Dem, DemLayout, DemParams, Stiffness};
use debrisflow_suite::dem_scenes::{
    hash01, still_sphere, BoxTerrain, DemBuffers, FlatPlane, UniformFlow,
};

const G: f64 = 9.81;
const RHO: f64 = 2600.0;
/// Contact duration (s) and restitution of the field scene (`caraballeda.toml`).
const T_C: f64 = 0.05;
const E: f64 = 0.3;

fn field_params() -> DemParams<f64> {
    let mut p = DemParams::new(Stiffness::ContactDuration { t_c: T_C }, E);
    p.steps_per_contact = 10.0;
    p
}

/// `π² + ln² e`.
fn pi2_ln2() -> f64 {
    std::f64::consts::PI.powi(2) + E.ln().powi(2)
}

struct Stack {
    /// Pair overlap and bed overlap of the small boulder at the end, m.
    pair: f64,
    bed: f64,
    /// Largest overlap over the run as a fraction of the smaller diameter in contact.
    worst: f64,
    /// Sub-steps (largest per fluid step) and particle-steps over the run.
    substeps: u32,
    particle_steps: u64,
    enduring: u64,
    resolved: u64,
    resting: bool,
}

/// A boulder of radius `rl` (m) resting on one of radius `rs` on a flat dry bed, both released
/// touching and at rest, vertically aligned (so the stack stays upright: the normals are exactly
/// vertical), run for 6 s in fluid steps of 0.05 s.
fn stack(rs: f64, rl: f64, impact_speed: f64) -> Stack {
    let resting = impact_speed > 0.0;
    let plane = FlatPlane::new(0.0, 50.0);
    let dry = UniformFlow::dry();
    let mut p = field_params();
    p.impact_speed = impact_speed;
    if !resting {
        // The resolved stack rings: let it damp out rather than freeze it calm.
        p.rest_speed = 0.0;
    }
    let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(2, 32));
    let mut dem = buf.dem(p).unwrap();
    dem.insert(&plane, still_sphere([0.0, 0.0, rs], rs, RHO))
        .unwrap();
    dem.insert(&plane, still_sphere([0.0, 0.0, 2.0 * rs + rl], rl, RHO))
        .unwrap();
    let (dt, mut t) = (0.05, 0.0);
    let mut out = Stack {
        pair: 0.0,
        bed: 0.0,
        worst: 0.0,
        substeps: 0,
        particle_steps: 0,
        enduring: 0,
        resolved: 0,
        resting: false,
    };
    for _ in 0..120 {
        let rep = dem.advance(&plane, &dry, t, dt).unwrap();
        t += dt;
        out.worst = out.worst.max(rep.max_overlap_ratio);
        out.substeps = out.substeps.max(rep.substeps);
        out.particle_steps += rep.particle_steps as u64;
        out.enduring += rep.enduring_clusters as u64;
        out.resolved += rep.clusters as u64;
    }
    let (a, b) = (dem.position(0).unwrap(), dem.position(1).unwrap());
    assert_eq!((a[0], a[1], b[0], b[1]), (0.0, 0.0, 0.0, 0.0));
    out.pair = rs + rl - (b[2] - a[2]);
    out.bed = rs - a[2];
    out.resting = dem.is_resting(0).unwrap() && dem.is_resting(1).unwrap();
    out
}

/// Large on small at rest, 2 m on 1 m (mass ratio 8) and 6 m on 1 m (216; the direct
/// solve of the cluster's contacts does not depend on the mass ratio). Exact statics of
/// the floored springs (multirate module doc): the pair's `K_N = ½ m_L (π² + ln²e)/t_c²`
/// carries the large boulder's weight, so `δ_pair = 2 g t_c²/(π² + ln²e)` = 4.33 mm
/// (0.43 % of the 1 m diameter, against 8 or 216 times that without the floor); the small one's bed contact has the spring of the
/// heavier member, `K_N = m_L (π² + ln²e)/t_c²`, and carries both weights,
/// `δ_bed = (1 + m_s/m_L) g t_c²/(π² + ln²e)`. Norms: with the default treatment
/// (implicit enduring contacts) both final overlaps within 1 % of these, the largest
/// overlap over the run below 1.5 × the static pair overlap (0.65 % of d: the implicit
/// settle does not overshoot like a ringing spring), the pair asleep at the end; the
/// resolved treatment (`impact_speed = 0`, resting off so that its ringing damps out
/// instead of freezing) settles to the same overlaps within 1 % and takes more than 5
/// times the particle-steps, the implicit run resolving fewer than a tenth of its
/// cluster-steps (the first steps after the release). The overlaps carry the weights: `K_N δ_pair = m_L g` and
/// `K_N δ_bed = (m_L + m_s) g` within the same 1 %.
#[test]
fn large_boulder_resting_on_small_one() {
    large_on_small(1.0);
}

#[test]
fn six_m_boulder_resting_on_one_m_one() {
    large_on_small(3.0);
}

fn large_on_small(rl: f64) {
    let rs = 0.5;
    let ms_ml = (rs / rl).powi(3);
    let pair_exact = 2.0 * G * T_C * T_C / pi2_ln2();
    let bed_exact = (1.0 + ms_ml) * G * T_C * T_C / pi2_ln2();
    let imp = stack(rs, rl, 0.01);
    let res = stack(rs, rl, 0.0);
    for (name, s) in [("implicit", &imp), ("resolved", &res)] {
        println!(
            "{name}: pair overlap {:.4e} m (exact {pair_exact:.4e}), bed {:.4e} m (exact {bed_exact:.4e}), \
             largest {:.3e} d, sub-steps {} per fluid step at most, particle-steps {}, \
             enduring/resolved cluster-steps {}/{}, resting {}",
            s.pair, s.bed, s.worst, s.substeps, s.particle_steps, s.enduring, s.resolved, s.resting
        );
        assert!(
            (s.pair - pair_exact).abs() < 0.01 * pair_exact,
            "{name} pair"
        );
        assert!((s.bed - bed_exact).abs() < 0.01 * bed_exact, "{name} bed");
    }
    assert!(imp.resting, "implicit not at rest");
    assert!(
        imp.worst < 1.5 * pair_exact / (2.0 * rs),
        "largest overlap {} d",
        imp.worst
    );
    assert!(imp.enduring > 0);
    assert!(
        10 * imp.resolved < res.resolved,
        "implicit run resolved {} cluster-steps",
        imp.resolved
    );
    assert!(res.resolved > 0);
    assert!(res.particle_steps > 5 * imp.particle_steps);
}

/// Marbles R = 12.5 mm, ρ_p = 2500 kg/m³, K_N = 1e5 N/m, e = 0.3, μ = 0.5, C_T = C_N: a
/// 5 × 5 × 4 pile (100) dropped into a 6 d box, as in `dem_rest.rs`.
fn pile(impact_speed: f64) -> (Vec<[f64; 3]>, u64, u64) {
    const R: f64 = 0.0125;
    const D: f64 = 2.0 * R;
    let lb = 6.0 * D;
    let bx = BoxTerrain::<f64>::new(lb, lb);
    let dry = UniformFlow::dry();
    let mut p = DemParams::new(Stiffness::Constant { k_n: 1e5 }, 0.3);
    p.ct_ratio = 1.0;
    p.impact_speed = impact_speed;
    let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(100, 800));
    let mut dem: Dem<'_, f64, 16> = buf.dem(p).unwrap();
    for k in 0..100 {
        let (ix, iy, iz) = (k % 5, (k / 5) % 5, k / 25);
        let jx = (hash01(3 * k as u64) - 0.5) * 0.02 * D;
        let jy = (hash01(3 * k as u64 + 1) - 0.5) * 0.02 * D;
        let shift = if iz % 2 == 1 { 0.52 * D } else { 0.0 };
        let x = R + 0.03 * D + shift + ix as f64 * 1.04 * D + jx;
        let y = R + 0.03 * D + shift + iy as f64 * 1.04 * D + jy;
        let z = R + 0.1 * D + iz as f64 * 1.1 * D;
        dem.insert(&bx, still_sphere([x, y, z], R, 2500.0)).unwrap();
    }
    let (dt, mut t) = (0.01, 0.0);
    let (mut steps, mut enduring) = (0u64, 0u64);
    for _ in 0..150 {
        let rep = dem.advance(&bx, &dry, t, dt).unwrap();
        steps += rep.particle_steps as u64;
        enduring += rep.enduring_clusters as u64;
        t += dt;
    }
    let pos = (0..100).map(|i| dem.position(i).unwrap()).collect();
    (pos, steps, enduring)
}

/// A settled pile, implicit against resolved. Norms: the centre of mass of the settled
/// pile (1.5 s) agrees within 2 % of a diameter in each coordinate and the mean height
/// of the top layer (the 25 highest) within 5 % of a diameter; every centre stays inside
/// the box; the implicit run uses enduring clusters.
#[test]
fn settled_pile_implicit_matches_resolved() {
    const R: f64 = 0.0125;
    const D: f64 = 2.0 * R;
    let (a, sa, ea) = pile(0.01);
    let (b, sb, _) = pile(0.0);
    let com = |p: &Vec<[f64; 3]>| {
        let mut c = [0.0; 3];
        for q in p {
            for k in 0..3 {
                c[k] += q[k] / p.len() as f64;
            }
        }
        c
    };
    let top = |p: &Vec<[f64; 3]>| {
        let mut z: Vec<f64> = p.iter().map(|q| q[2]).collect();
        z.sort_by(|x, y| y.partial_cmp(x).unwrap());
        z[..25].iter().sum::<f64>() / 25.0
    };
    let (ca, cb) = (com(&a), com(&b));
    println!(
        "pile: implicit COM {ca:?} top {:.5} ({sa} particle-steps, {ea} enduring cluster-steps); \
         resolved COM {cb:?} top {:.5} ({sb} particle-steps)",
        top(&a),
        top(&b)
    );
    for k in 0..3 {
        assert!((ca[k] - cb[k]).abs() < 0.02 * D, "COM {k}");
    }
    assert!((top(&a) - top(&b)).abs() < 0.05 * D);
    for q in &a {
        assert!(q[2] > 0.99 * R && q[0] > 0.99 * R && q[1] > 0.99 * R);
    }
    assert!(ea > 0);
}

/// A resting deposit wakes when the flow rises. Two 1 m boulders side by side, touching,
/// on a flat bed under 2 m of still water (Constant drag C_d = 0.44), go to rest (4 s);
/// then the flow speeds up at 0.2 m/s per second. Held, a boulder's fluid force at zero
/// velocity is its buoyant weight `W_b` plus the drag `½ ρ C_d π r² u²` (eq 15); it wakes
/// when that changes by more than `rest_force_ratio m g` = 2 % of its weight, at
/// `u_w = √(0.02 m g/(½ ρ C_d π r²))` = 1.243 m/s, and (the particles do not rotate) it
/// slides once the drag passes the bed's Coulomb capacity `μ W_b`, at
/// `u_s = √(μ W_b/(½ ρ C_d π r²))` = 4.88 m/s. Norms: both wake in the same fluid step
/// (the deposit wakes as one), the first whose flow is faster than `u_w`; they stay
/// within 1 cm of their place while the flow is below 0.95 `u_s` (held by friction,
/// asleep or awake); and they have moved downstream by more than 0.5 m when the flow
/// reaches 1.3 `u_s`.
#[test]
fn resting_deposit_wakes_when_flow_rises() {
    let r = 0.5;
    let plane = FlatPlane::new(0.0, 500.0);
    let mut p = field_params();
    p.drag = debrisflow_kernel::dem::DragLaw::Constant { cd: 0.44 };
    let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(2, 32));
    let mut dem = buf.dem(p).unwrap();
    dem.insert(&plane, still_sphere([0.0, -r, r], r, RHO))
        .unwrap();
    dem.insert(&plane, still_sphere([0.0, r, r], r, RHO))
        .unwrap();
    let still = UniformFlow::new(2.0, 2.0, 0.0, 0.0);
    let (dt, mut t) = (0.05, 0.0);
    for _ in 0..80 {
        dem.advance(&plane, &still, t, dt).unwrap();
        t += dt;
    }
    assert!(dem.is_resting(0).unwrap() && dem.is_resting(1).unwrap());
    let pi = std::f64::consts::PI;
    let m = RHO * 4.0 / 3.0 * pi * r * r * r;
    let drag = 0.5 * 1000.0 * 0.44 * pi * r * r;
    let u_w = (0.02 * m * G / drag).sqrt();
    let w_b = m * G * (RHO - 1000.0) / RHO;
    let u_s = (0.5 * w_b / drag).sqrt();
    let x0 = dem.position(0).unwrap()[0];
    let mut woke_at = None;
    let mut wakes = 0;
    let mut k = 0;
    loop {
        k += 1;
        let u = 0.2 * k as f64 * dt;
        let flow = UniformFlow::new(2.0, 2.0, u, 0.0);
        let rep = dem.advance(&plane, &flow, t, dt).unwrap();
        t += dt;
        if rep.woken > 0 {
            wakes += 1;
        }
        if woke_at.is_none() && rep.woken > 0 {
            assert_eq!(rep.woken, 2, "the deposit wakes as one");
            assert!(!dem.is_resting(0).unwrap() && !dem.is_resting(1).unwrap());
            woke_at = Some(u);
        }
        let dx = dem.position(0).unwrap()[0] - x0;
        let dx1 = dem.position(1).unwrap()[0] - x0;
        if u < 0.95 * u_s {
            assert!(
                dx.abs() < 0.01 && dx1.abs() < 0.01,
                "moved {dx} m at u = {u} m/s"
            );
        }
        if u >= 1.3 * u_s {
            println!(
                "first woken at u = {:.3} m/s (u_w = {u_w:.4} m/s), {wakes} wake-ups; \
                 u_s = {u_s:.3} m/s; moved {dx:.3} m, {dx1:.3} m by u = {u:.2} m/s",
                woke_at.unwrap()
            );
            assert!(dx > 0.5 && dx1 > 0.5);
            break;
        }
    }
    let u = woke_at.expect("never woke");
    assert!(
        u > u_w && u - 0.2 * dt <= u_w,
        "woke at {u} m/s, u_w = {u_w}"
    );
}

/// A mixed-size pile: a 6 m boulder (mass ratio 216) in the hollow of four 1 m ones
/// touching in a square on a flat dry bed, all released at rest in contact, 6 s in fluid
/// steps of 0.05 s. Returns the positions, the largest overlap over the run as a fraction
/// of the smaller diameter in contact, and the enduring and resolved cluster-steps.
fn mixed_pile(impact_speed: f64) -> (Vec<[f64; 3]>, f64, u64, u64) {
    let (rs, rl) = (0.5, 3.0);
    let plane = FlatPlane::new(0.0, 50.0);
    let dry = UniformFlow::dry();
    let mut p = field_params();
    p.impact_speed = impact_speed;
    if impact_speed == 0.0 {
        p.rest_speed = 0.0;
    }
    let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(5, 64));
    let mut dem = buf.dem(p).unwrap();
    for (x, y) in [(-rs, -rs), (rs, -rs), (-rs, rs), (rs, rs)] {
        dem.insert(&plane, still_sphere([x, y, rs], rs, RHO))
            .unwrap();
    }
    let zc = rs + ((rs + rl).powi(2) - 2.0 * rs * rs).sqrt();
    dem.insert(&plane, still_sphere([0.0, 0.0, zc], rl, RHO))
        .unwrap();
    let (dt, mut t) = (0.05, 0.0);
    let (mut worst, mut enduring, mut resolved) = (0.0f64, 0u64, 0u64);
    for _ in 0..120 {
        let rep = dem.advance(&plane, &dry, t, dt).unwrap();
        t += dt;
        worst = worst.max(rep.max_overlap_ratio);
        enduring += rep.enduring_clusters as u64;
        resolved += rep.clusters as u64;
    }
    let pos = (0..5).map(|i| dem.position(i).unwrap()).collect();
    (pos, worst, enduring, resolved)
}

/// The scales of the 6 m / 1 m piles: the small radius, m; the small and large masses,
/// kg; the bed stiffness floored by the large mass, `m_L (π² + ln²e)/t_c²`, N/m; and the
/// static pair overlap of a 6 m boulder carried alone, `2 g t_c²/(π² + ln²e)`, m.
struct WedgedScales {
    rs: f64,
    ms: f64,
    ml: f64,
    k_bed: f64,
    pair_exact: f64,
}

fn wedged_scales() -> WedgedScales {
    let (rs, rl) = (0.5f64, 3.0f64);
    let pi = std::f64::consts::PI;
    let ml = RHO * 4.0 / 3.0 * pi * rl.powi(3);
    WedgedScales {
        rs,
        ms: RHO * 4.0 / 3.0 * pi * rs.powi(3),
        ml,
        k_bed: ml * pi2_ln2() / (T_C * T_C),
        pair_exact: 2.0 * G * T_C * T_C / pi2_ln2(),
    }
}

/// The mixed-size pile settled, implicit (direct solve, mass ratio 216) against resolved
/// (`impact_speed = 0`, sub-steps of the floored contact duration). Norms: the bed
/// overlaps of the implicit run carry the pile's weight, `Σ K_N (r_s − z_i) =
/// (m_L + 4 m_s) g` within 1 % with the floored bed spring `K_N = m_L (π² + ln²e)/t_c²`
/// (the resolved run still rings at 6 s, its balance is printed, not bounded); the largest
/// overlap over the implicit run below 1.5 times the static pair overlap of a 6 m boulder
/// carried alone, `2 g t_c²/(π² + ln²e)` over the 1 m diameter; every final centre of
/// the two runs within 0.5 mm (0.05 % of the small diameter); the implicit run resolves
/// fewer than a tenth of the resolved run's cluster-steps (the first steps after the
/// release).
#[test]
fn mixed_pile_implicit_matches_resolved() {
    let WedgedScales {
        rs,
        ms,
        ml,
        k_bed,
        pair_exact,
    } = wedged_scales();
    let (a, worst, ea, ra) = mixed_pile(0.01);
    let (b, worst_b, eb, rb) = mixed_pile(0.0);
    let mut balance = Vec::new();
    for (name, pos) in [("implicit", &a), ("resolved", &b)] {
        let carried: f64 = pos[..4].iter().map(|q| k_bed * (rs - q[2])).sum();
        let weight = (ml + 4.0 * ms) * G;
        println!(
            "{name}: bed forces {carried:.6e} N against the weight {weight:.6e} N ({:+.3e}); \
             large boulder at z = {:.6} m",
            carried / weight - 1.0,
            pos[4][2]
        );
        balance.push((carried / weight - 1.0).abs());
    }
    let mut dmax = 0.0f64;
    for (p, q) in a.iter().zip(b.iter()) {
        for k in 0..3 {
            dmax = dmax.max((p[k] - q[k]).abs());
        }
    }
    println!(
        "largest overlap {worst:.3e} d implicit, {worst_b:.3e} d resolved (static pair \
         {:.3e} d); centres within {dmax:.3e} m; implicit enduring/resolved cluster-steps \
         {ea}/{ra}, resolved run {eb}/{rb}",
        pair_exact / (2.0 * rs)
    );
    assert!(balance[0] < 0.01, "implicit balance {}", balance[0]);
    assert!(
        worst < 1.5 * pair_exact / (2.0 * rs),
        "largest overlap {worst} d"
    );
    assert!(dmax < 5e-4, "centres differ by {dmax} m");
    assert!(
        ea > 0 && 10 * ra < rb,
        "implicit: {ea} enduring, {ra} resolved"
    );
}

/// Two mixed piles side by side and a light boulder between them: each 6 m boulder
/// (mass ratio 216) in the hollow of four 1 m ones touching in a square, the two large
/// ones 6.6 m apart, and a 1 m boulder wedged between them (touching both, above the
/// bed), all on a flat bed, released at rest in contact, `steps` fluid steps of `dt` (s)
/// in `flow`. Eighteen loaded contacts (54 rows): more than one direct block. Returns the
/// positions, the largest overlap over the run as a fraction of the smaller diameter in
/// contact, and the enduring, resolved and overflowed cluster-steps.
fn wedged_piles(
    impact_speed: f64,
    (dt, steps): (f64, usize),
    flow: &UniformFlow<f64>,
) -> (Vec<[f64; 3]>, f64, u64, u64, u64) {
    let (rs, rl, half) = (0.5f64, 3.0f64, 3.3f64);
    let plane = FlatPlane::new(0.0, 50.0);
    let mut p = field_params();
    p.impact_speed = impact_speed;
    // The field's mud (caraballeda.toml).
    p.fluid_density = 1531.0;
    if impact_speed == 0.0 {
        p.rest_speed = 0.0;
    }
    let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(11, 64));
    let mut dem = buf.dem(p).unwrap();
    let zc = rs + ((rs + rl).powi(2) - 2.0 * rs * rs).sqrt();
    for xc in [-half, half] {
        for (x, y) in [(-rs, -rs), (rs, -rs), (-rs, rs), (rs, rs)] {
            dem.insert(&plane, still_sphere([xc + x, y, rs], rs, RHO))
                .unwrap();
        }
    }
    for xc in [-half, half] {
        dem.insert(&plane, still_sphere([xc, 0.0, zc], rl, RHO))
            .unwrap();
    }
    let zw = zc + ((rs + rl).powi(2) - half * half).sqrt();
    dem.insert(&plane, still_sphere([0.0, 0.0, zw], rs, RHO))
        .unwrap();
    let mut t = 0.0;
    let (mut worst, mut enduring, mut resolved, mut overflows) = (0.0f64, 0u64, 0u64, 0u64);
    for _ in 0..steps {
        let rep = dem.advance(&plane, flow, t, dt).unwrap();
        t += dt;
        worst = worst.max(rep.max_overlap_ratio);
        enduring += rep.enduring_clusters as u64;
        resolved += rep.clusters as u64;
        overflows += rep.enduring_overflows as u64;
    }
    let pos = (0..11).map(|i| dem.position(i).unwrap()).collect();
    (pos, worst, enduring, resolved, overflows)
}

/// The wedged piles settled, implicit against resolved. The implicit solve takes its
/// blocks along the contact graph, each contact with its lighter body, lightest first,
/// so that the coupling left between blocks goes through a heavy body and the block
/// Gauss–Seidel converges whatever the mass ratio: the cluster (mass ratio 216, more
/// than one block) is solved implicitly, overflowing to sub-steps at most once (the
/// first enduring step after the release, whose loaded contacts are still being found;
/// with blocks in link order and the mass-ratio limit every such step overflowed).
/// Norms: at most one enduring overflow; the bed overlaps of the implicit run carry the whole weight,
/// `Σ K_N (r_s − z_i) = (2 m_L + 9 m_s) g` within 1 % with the floored bed spring
/// `K_N = m_L (π² + ln²e)/t_c²` (the resolved run's balance is printed); the largest
/// overlap over the implicit run below 1.5 times the static pair overlap of a 6 m
/// boulder carried alone, `2 g t_c²/(π² + ln²e)` over the 1 m diameter; every final
/// centre of the two runs within 1 mm (0.1 % of the small diameter); the implicit run
/// resolves fewer than a tenth of the resolved run's cluster-steps.
#[test]
fn wedged_mixed_piles_implicit_without_overflow() {
    let WedgedScales {
        rs,
        ms,
        ml,
        k_bed,
        pair_exact,
    } = wedged_scales();
    let dry = UniformFlow::dry();
    let (a, worst, ea, ra, oa) = wedged_piles(0.01, (0.05, 120), &dry);
    let (b, worst_b, eb, rb, _) = wedged_piles(0.0, (0.05, 120), &dry);
    let mut balance = Vec::new();
    for (name, pos) in [("implicit", &a), ("resolved", &b)] {
        let carried: f64 = pos[..8].iter().map(|q| k_bed * (rs - q[2])).sum();
        let weight = (2.0 * ml + 9.0 * ms) * G;
        println!(
            "{name}: bed forces {carried:.6e} N against the weight {weight:.6e} N ({:+.3e}); \
             wedge at z = {:.6} m",
            carried / weight - 1.0,
            pos[10][2]
        );
        balance.push((carried / weight - 1.0).abs());
    }
    let mut dmax = 0.0f64;
    for (p, q) in a.iter().zip(b.iter()) {
        for k in 0..3 {
            dmax = dmax.max((p[k] - q[k]).abs());
        }
    }
    println!(
        "largest overlap {worst:.3e} d implicit, {worst_b:.3e} d resolved (static pair \
         {:.3e} d); centres within {dmax:.3e} m; implicit enduring/resolved/overflowed \
         cluster-steps {ea}/{ra}/{oa}, resolved run {eb}/{rb}",
        pair_exact / (2.0 * rs)
    );
    assert!(oa <= 1, "{oa} enduring overflows");
    assert!(balance[0] < 0.01, "implicit balance {}", balance[0]);
    assert!(
        worst < 1.5 * pair_exact / (2.0 * rs),
        "largest overlap {worst} d"
    );
    assert!(dmax < 1e-3, "centres differ by {dmax} m");
    assert!(
        ea > 0 && 10 * ra < rb,
        "implicit: {ea} enduring, {ra} resolved"
    );
}

/// The wedged piles of [`wedged_mixed_piles_implicit_without_overflow`] (mass ratio 216,
/// two direct blocks) in fluid steps of 0.5 s, those of the field fan near its flood peak:
/// dry, then under 8 m of still mud and of mud flowing at 2 m/s (too slow to move the
/// piles). Each enduring step is a tenth of a second, whose block Gauss–Seidel does not
/// reach the force tolerance (10⁻⁶ of the largest) within its passes; it is kept when its
/// last pass moved no contact by more than 10⁻⁴ of the smaller diameter (`deposit::DRIFT`)
/// instead of being resolved at the floored contact duration (hundreds of sub-steps).
/// Norms: at most one enduring overflow in each run (the first step after the release;
/// with the force tolerance alone there were 4 dry, each resolving the rest of a fluid step
/// in up to 735 sub-steps); the largest overlap below 1.5 times the static pair overlap
/// of a 6 m boulder carried alone, `2 g t_c²/(π² + ln²e)` over the 1 m diameter; the bed
/// overlaps carry the whole buoyant weight, `Σ K_N (r_s − z_i) = (2 m_L + 9 m_s) g
/// (1 − ρ_f/ρ_s)`, within 1 %; dry, every final centre within 1 mm of the run in fluid
/// steps of 0.05 s.
#[test]
fn wedged_mixed_piles_settle_in_field_steps() {
    let WedgedScales {
        rs,
        ms,
        ml,
        k_bed,
        pair_exact,
    } = wedged_scales();
    let dry = UniformFlow::dry();
    let (fine, ..) = wedged_piles(0.01, (0.05, 120), &dry);
    for (name, flow, rho_f) in [
        ("dry", dry, 0.0),
        ("still mud", UniformFlow::new(8.0, 8.0, 0.0, 0.0), 1531.0),
        ("mud at 2 m/s", UniformFlow::new(8.0, 8.0, 2.0, 0.0), 1531.0),
    ] {
        let (a, worst, ea, ra, oa) = wedged_piles(0.01, (0.5, 12), &flow);
        let carried: f64 = a[..8].iter().map(|q| k_bed * (rs - q[2])).sum();
        let weight = (2.0 * ml + 9.0 * ms) * G * (1.0 - rho_f / RHO);
        let balance = carried / weight - 1.0;
        let mut dmax = 0.0f64;
        for (p, q) in a.iter().zip(fine.iter()) {
            for k in 0..3 {
                dmax = dmax.max((p[k] - q[k]).abs());
            }
        }
        println!(
            "{name}: largest overlap {worst:.3e} d (static pair {:.3e} d); enduring/resolved/\
             overflowed cluster-steps {ea}/{ra}/{oa}; bed balance {balance:+.3e}; centres \
             within {dmax:.3e} m of the 0.05 s run",
            pair_exact / (2.0 * rs)
        );
        assert!(oa <= 1, "{name}: {oa} enduring overflows");
        assert!(
            worst < 1.5 * pair_exact / (2.0 * rs),
            "{name}: largest overlap {worst} d"
        );
        assert!(balance.abs() < 0.01, "{name}: balance {balance}");
        if name == "dry" {
            assert!(dmax < 1e-3, "centres differ by {dmax} m");
        }
    }
}

/// A row on a dry flat bed, all touching the next: a 3 m boulder H, a 2 m one M, a 1 m
/// one L, and a second 1 m one L₂ arriving at 0.5 m/s against L (an impact, so the
/// cluster of four is resolved by sub-steps). The shortest contact present is L's bed
/// contact under the spring of M, its heaviest neighbour: `t_c √(m_L/m_M)` (the
/// stiffness floor, multirate module doc); L₂ and L are nowhere near H. Norms: the first
/// fluid step (0.05 s) takes `⌈Δt / (t_c √(m_L/m_M) / 10)⌉` = 29 sub-steps (the cluster's
/// lightest and heaviest, `t_c √(m_L/m_H)`, would take 52); the run with `steps_per_contact`
/// 40 (four times finer) ends within 1 mm of it, every boulder, after 1 s.
#[test]
fn resolved_step_follows_the_contacts_present() {
    let (rh, rm, rl): (f64, f64, f64) = (1.5, 1.0, 0.5);
    let row = |steps_per_contact: f64| {
        let plane = FlatPlane::new(0.0, 50.0);
        let dry = UniformFlow::dry();
        let mut p = field_params();
        p.steps_per_contact = steps_per_contact;
        let mut buf = DemBuffers::<f64, 16>::new(DemLayout::new(4, 32));
        let mut dem = buf.dem(p).unwrap();
        let gap = 1e-3;
        let xh = 0.0;
        // Spheres on a flat bed touch at a horizontal distance 2 √(r_i r_j).
        let xm = xh + 2.0 * (rh * rm).sqrt() + gap;
        let xl = xm + 2.0 * (rm * rl).sqrt() + gap;
        let xl2 = xl + 2.0 * rl + gap;
        for (x, r) in [(xh, rh), (xm, rm), (xl, rl)] {
            dem.insert(&plane, still_sphere([x, 0.0, r], r, RHO))
                .unwrap();
        }
        let mut l2 = still_sphere([xl2, 0.0, rl], rl, RHO);
        l2.velocity = [-0.5, 0.0, 0.0];
        dem.insert(&plane, l2).unwrap();
        let (dt, mut t) = (0.05, 0.0);
        let first = dem.advance(&plane, &dry, t, dt).unwrap();
        t += dt;
        for _ in 1..20 {
            dem.advance(&plane, &dry, t, dt).unwrap();
            t += dt;
        }
        let x: Vec<[f64; 3]> = (0..4).map(|i| dem.position(i).unwrap()).collect();
        (first.substeps, first.clusters, x)
    };
    let (n10, clusters, x10) = row(10.0);
    let (n40, _, x40) = row(40.0);
    let ratio = (rl / rm).powi(3);
    let expect = (0.05 / (T_C * ratio.sqrt() / 10.0)).ceil() as u32;
    let worst = x10
        .iter()
        .zip(&x40)
        .map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).abs()).fold(0.0, f64::max))
        .fold(0.0, f64::max);
    println!(
        "row: {n10} sub-steps in the first fluid step (expected {expect}, {clusters} cluster), {n40} at 40 per contact; \
         largest position difference {worst:.2e} m; L2 at x = {:.4} / {:.4} m",
        x10[3][0], x40[3][0]
    );
    assert_eq!(clusters, 1);
    assert_eq!(n10, expect);
    assert!(worst < 1e-3, "{worst}");
}
