//! `debrisflow trade --quick` in the test suite: the study runs, writes its CSV, PNG and
//! report, and shows the trends that must hold.
//!
//! Criteria (stated in `docs/trade.md`):
//! - f64, default settings (Cr 0.5, e 0.8): every fluid case's error falls strictly as the
//!   mesh is refined (Ritter, Stoker, Thacker, Bingham; Exp 2 against its fine run);
//! - every f32 and fast32 run of the fluid cases and Exp 2 completes, with an error ≤
//!   [`PRECISION_FACTOR`] × the f64 error on the same mesh (the DEM incline is exempt: f32 cannot resolve the 1.6e-7 m
//!   static overlap of a 1e6 N/m marble 1 m from the origin, see `docs/trade.md`);
//! - Ritter and Stoker: error at Cr 0.5 below the error at Cr 2.85 (the limit), and Cr 3
//!   refused by the kernel's parameter check.

use debrisflow::scene::Precision;
use debrisflow::trade::{self, Plan, Point};

/// f32 / fast32 error over the f64 error on the same mesh, at most.
const PRECISION_FACTOR: f64 = 1.05;

fn f64_levels<'a>(pts: &'a [Point], case: &str) -> Vec<&'a Point> {
    let mut v: Vec<&Point> = pts
        .iter()
        .filter(|p| p.case == case && p.sweep == "precision-mesh" && p.precision == Precision::F64)
        .collect();
    v.sort_by(|a, b| a.resolution.total_cmp(&b.resolution));
    v
}

#[test]
fn quick_trade_study() {
    let dir = std::env::temp_dir().join(format!("debrisflow-trade-quick-{}", std::process::id()));
    let plan = Plan {
        quick: true,
        scratch: dir.join("runs"),
    };
    let t0 = std::time::Instant::now();
    let study = trade::run_study(&plan, &mut |_| {}).expect("study");
    let wall = t0.elapsed().as_secs_f64();
    println!("quick study: {} points in {wall:.1} s", study.points.len());
    let pts = &study.points;

    for case in ["ritter", "stoker", "thacker", "bingham", "exp2"] {
        let lv = f64_levels(pts, case);
        assert!(lv.len() >= 2, "{case}: {} f64 levels", lv.len());
        for w in lv.windows(2) {
            assert!(
                w[0].ok() && w[1].ok(),
                "{case}: {} / {}",
                w[0].status,
                w[1].status
            );
            println!(
                "{case} f64 {} {:.4e} -> {} {:.4e}",
                w[0].mesh, w[0].error, w[1].mesh, w[1].error
            );
            assert!(
                w[1].error < w[0].error,
                "{case}: finer mesh {} not better",
                w[1].mesh
            );
        }
        for p in pts.iter().filter(|p| {
            p.case == case && p.sweep == "precision-mesh" && p.precision != Precision::F64
        }) {
            let base = lv.iter().find(|b| b.mesh == p.mesh).expect("f64 twin");
            assert!(
                p.ok(),
                "{case} {} {} failed: {}",
                p.precision.name(),
                p.mesh,
                p.status
            );
            let r = p.error / base.error;
            println!(
                "{case} {} {}: error ratio to f64 {r:.4}",
                p.precision.name(),
                p.mesh
            );
            assert!(
                r <= PRECISION_FACTOR,
                "{case} {} {}: ratio {r}",
                p.precision.name(),
                p.mesh
            );
        }
    }
    for case in ["ritter", "stoker"] {
        let at = |cr: f64| {
            pts.iter()
                .find(|p| p.case == case && p.sweep == "courant" && (p.courant - cr).abs() < 1e-12)
                .expect("courant point")
        };
        assert!(
            at(0.5).error < at(2.85).error,
            "{case}: Cr 0.5 not better than 2.85"
        );
        // Past the limit the kernel refuses the parameters, with a message naming them.
        let past = at(3.0);
        assert!(
            !past.ok() && past.status.contains("courant"),
            "{case}: Cr 3 not refused: {}",
            past.status
        );
    }
    assert!(pts.iter().any(|p| p.pareto));

    // The outputs.
    std::fs::create_dir_all(&dir).unwrap();
    trade::table(pts).write(&dir.join("trade.csv")).unwrap();
    let fig = trade::plot(pts).unwrap();
    fig.picture.write(&dir.join("trade.png")).unwrap();
    let md = trade::markdown(&study, true);
    assert!(
        md.contains("bit-exact validation")
            && md.contains("hazard map")
            && md.contains("early-warning")
    );
    let csv = std::fs::read_to_string(dir.join("trade.csv")).unwrap();
    assert_eq!(csv.lines().count(), pts.len() + 1);
    assert!(std::fs::metadata(dir.join("trade.png")).unwrap().len() > 1000);
    let _ = std::fs::remove_dir_all(&dir);
}
