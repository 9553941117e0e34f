//! `[[boundary]]`: which mesh tag each entry is about, and its condition (wall, inflow
//! with its hydrograph, outflow, imposed stage).

use super::Ctx;
use crate::error::Result;
use crate::inputs::read_hydrograph;
use crate::mesh_io::HostMesh;
use crate::scene::schema::{
    BoundaryKeys, BoundaryKindKeys, InflowKeys, OutflowKeys, SubcriticalOutflow,
};
use crate::scene::{Boundary, BoundaryCondition};
use debrisflow_kernel::fluid::RATING_POINTS;
use std::collections::BTreeMap;

/// The boundary conditions in tag order; `wall_friction` is the walls' default friction
/// coefficient C_w.
pub(super) fn resolve_boundaries(
    cx: &Ctx<'_>,
    bs: &[BoundaryKeys],
    mesh: &HostMesh,
    wall_friction: f64,
) -> Result<Vec<Boundary>> {
    let mut out: BTreeMap<u32, Boundary> = BTreeMap::new();
    for (k, b) in bs.iter().enumerate() {
        let key = format!("boundary[{k}]");
        let tag = resolve_tag(cx, &key, &b.tag, mesh)?;
        let condition = condition(cx, &key, &b.kind, wall_friction)?;
        if out.contains_key(&tag) {
            return Err(cx.err(
                &format!("{key}.tag"),
                format!("tag {tag} already has a boundary condition"),
            ));
        }
        out.insert(
            tag,
            Boundary {
                tag,
                name: mesh.tag_names.get(&tag).cloned(),
                condition,
            },
        );
    }
    Ok(out.into_values().collect())
}

/// Up to ten names, each in backticks (so an error cuts a long one), and how many there
/// are when there are more.
fn name_list<'a>(names: impl ExactSizeIterator<Item = &'a String>) -> String {
    let n = names.len();
    let mut out: Vec<String> = names.take(10).map(|s| format!("`{s}`")).collect();
    if n > 10 {
        out.push(format!("… ({n} in all)"));
    }
    out.join(", ")
}

/// The mesh tag that `tag` (a name or a number) of entry `key` names; it must be on
/// the mesh boundary.
fn resolve_tag(cx: &Ctx<'_>, key: &str, tag: &toml::Value, mesh: &HostMesh) -> Result<u32> {
    let tag = match tag {
        toml::Value::Integer(t) if (0..=u32::MAX as i64).contains(t) => *t as u32,
        toml::Value::String(n) => mesh.tag_by_name(n).ok_or_else(|| {
            cx.err(
                &format!("{key}.tag"),
                format!(
                    "the mesh has no tag named `{n}` (names: {})",
                    name_list(mesh.tag_names.values())
                ),
            )
        })?,
        other => {
            return Err(cx.err(
                &format!("{key}.tag"),
                format!("expected a tag name (string) or number (integer >= 0), found `{other}`"),
            ))
        }
    };
    let used = mesh.tag_counts();
    if !used.contains_key(&tag) {
        return Err(cx.err(
            &format!("{key}.tag"),
            format!(
                "tag {tag} is on no boundary edge of the mesh (tags used: {:?})",
                used.keys().collect::<Vec<_>>()
            ),
        ));
    }
    Ok(tag)
}

fn condition(
    cx: &Ctx<'_>,
    key: &str,
    kind: &BoundaryKindKeys,
    wall_friction: f64,
) -> Result<BoundaryCondition> {
    let kk = |s: &str| format!("{key}.{s}");
    Ok(match kind {
        BoundaryKindKeys::Wall(w) => BoundaryCondition::Wall {
            friction: super::fluid::wall_law(cx, key, "slip", "friction", w.slip, w.friction)?
                .unwrap_or(wall_friction),
        },
        BoundaryKindKeys::Inflow(i) => inflow(cx, key, i)?,
        BoundaryKindKeys::Outflow(o) => outflow(cx, key, o)?,
        BoundaryKindKeys::Stage(s) => {
            let s = s.stage.ok_or_else(|| {
                cx.err(
                    &kk("stage"),
                    "a stage boundary needs `stage` (free-surface elevation, m)",
                )
            })?;
            if !s.is_finite() {
                return Err(cx.err(&kk("stage"), "expected a finite elevation in m"));
            }
            BoundaryCondition::Stage(s)
        }
    })
}

/// An outflow: critical depth (default), transmissive, or a rating curve when the flow
/// leaves subcritically.
fn outflow(cx: &Ctx<'_>, key: &str, o: &OutflowKeys) -> Result<BoundaryCondition> {
    let kk = |s: &str| format!("{key}.{s}");
    let sub = match (o.subcritical, &o.rating) {
        (Some(s), _) => s,
        (None, Some(_)) => SubcriticalOutflow::Rating,
        (None, None) => SubcriticalOutflow::Critical,
    };
    Ok(match (sub, &o.rating) {
        (SubcriticalOutflow::Critical, None) => BoundaryCondition::Outflow { critical: true },
        (SubcriticalOutflow::Transmissive, None) => BoundaryCondition::Outflow { critical: false },
        (SubcriticalOutflow::Rating, Some(points)) => {
            rating_points(cx, &kk("rating"), points)?;
            BoundaryCondition::OutflowRating(points.clone())
        }
        (SubcriticalOutflow::Rating, None) => {
            return Err(cx.err(
                &kk("rating"),
                "`subcritical = \"rating\"` needs `rating`, the [[depth m, unit discharge m^2/s], ...] points",
            ))
        }
        (_, Some(_)) => {
            return Err(cx.err(
                &kk("rating"),
                "a rating curve is used only with `subcritical = \"rating\"`",
            ))
        }
    })
}

/// Checks rating-curve points: 2 to `RATING_POINTS`, finite, depth ≥ 0 strictly
/// increasing (also once rounded to f32, the precision a run may take), discharge ≥ 0
/// non-decreasing.
fn rating_points(cx: &Ctx<'_>, key: &str, points: &[[f64; 2]]) -> Result<()> {
    let n = points.len();
    if !(2..=RATING_POINTS).contains(&n) {
        return Err(cx.err(
            key,
            format!("expected 2 to {RATING_POINTS} [depth, discharge] points, found {n}"),
        ));
    }
    for (i, p) in points.iter().enumerate() {
        if !(p[0].is_finite() && p[1].is_finite() && p[0] >= 0.0 && p[1] >= 0.0) {
            return Err(cx.err(
                key,
                format!("point {i}: expected finite depth >= 0 m and discharge >= 0 m^2/s"),
            ));
        }
        if i > 0 {
            let q = points[i - 1];
            if !(p[0] > q[0] && (p[0] as f32) > (q[0] as f32) && p[1] >= q[1]) {
                return Err(cx.err(
                    key,
                    format!(
                        "point {i}: depths must increase strictly (also in f32) and discharges must not decrease"
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// An inflow: its hydrograph read and scaled by `q_scale`, or so that it delivers
/// `sediment_volume`.
fn inflow(cx: &Ctx<'_>, key: &str, b: &InflowKeys) -> Result<BoundaryCondition> {
    let kk = |s: &str| format!("{key}.{s}");
    let f = b.hydrograph.as_ref().ok_or_else(|| {
        cx.err(
            &kk("hydrograph"),
            "an inflow needs a hydrograph CSV (`t,Q[,Cv]`)",
        )
    })?;
    let h = read_hydrograph(&cx.path(f))?;
    let cv = match b.cv {
        Some(c) => {
            if h.cv.is_some() {
                return Err(cx.err(&kk("cv"), "the hydrograph has a Cv column already"));
            }
            Some(cx.range(&kk("cv"), c, 0.0, 1.0, false, true, "(volume fraction)")?)
        }
        None => None,
    };
    let scale = cx.range(
        &kk("q_scale"),
        b.q_scale.unwrap_or(1.0),
        0.0,
        f64::INFINITY,
        true,
        true,
        "",
    )?;
    let scale = match b.sediment_volume {
        Some(target) => {
            if b.q_scale.is_some() {
                return Err(cx.err(
                    &kk("sediment_volume"),
                    "give either `q_scale` or `sediment_volume`, not both",
                ));
            }
            let target = cx.positive(&kk("sediment_volume"), target, "m^3")?;
            let base = match (&h.cv, cv) {
                (Some(_), _) => h.sediment_volume(),
                (None, Some(c)) => c * h.volume(),
                (None, None) => 0.0,
            };
            if !(base > 0.0) {
                return Err(cx.err(
                    &kk("sediment_volume"),
                    "needs a hydrograph that delivers sediment (a Cv column or `cv` > 0, and Q > 0)",
                ));
            }
            target / base
        }
        None => scale,
    };
    let supercritical_depth = match b.supercritical_depth {
        Some(d) => Some(cx.positive(&kk("supercritical_depth"), d, "m")?),
        None => None,
    };
    Ok(BoundaryCondition::Inflow {
        hydrograph: h.scaled(scale),
        cv,
        supercritical_depth,
    })
}
