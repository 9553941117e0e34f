//! `[mesh]` and `[topography]`: the mesh from a file or a generator, the scene's names
//! for its tags, and the bed applied to it.

use super::Ctx;
use crate::error::Result;
use crate::mesh_io::generate::{
    self, FanParams, FlumeParams, PlatformEdges, SideTags, StripParams,
};
use crate::mesh_io::renumber::{Numbering, Renumbering};
use crate::mesh_io::{read_mesh, HostMesh};
use crate::scene::schema::{EdgesName, FanKeys, FlumeKeys, MeshKeys, StripKeys, TopographyKeys};
use crate::scene::MeshSource;
use crate::topo::{read_asc, Topography};

/// The mesh and where it came from, with the scene's tag names applied.
pub(super) fn resolve_mesh(cx: &Ctx<'_>, m: &MeshKeys) -> Result<(MeshSource, HostMesh)> {
    let given = [
        m.file.is_some(),
        m.strip.is_some(),
        m.flume.is_some(),
        m.caraballeda.is_some(),
    ];
    if given.iter().filter(|g| **g).count() != 1 {
        return Err(cx.err(
            "mesh",
            "expected exactly one of `file`, [mesh.strip], [mesh.flume], [mesh.caraballeda]",
        ));
    }
    let gen_err = |key: &str, e: String| cx.err(key, e);
    let (src, mut mesh) = if let Some(f) = &m.file {
        let p = cx.path(f);
        let mesh = read_mesh(&p)?;
        (MeshSource::File(p), mesh)
    } else if let Some(s) = &m.strip {
        let p = strip_params(s);
        let mesh = generate::strip(&p).map_err(|e| gen_err("mesh.strip", e))?;
        (MeshSource::Strip(p), mesh)
    } else if let Some(f) = &m.flume {
        let p = flume_params(f);
        let mesh = generate::flume(&p).map_err(|e| gen_err("mesh.flume", e))?;
        (MeshSource::Flume(p), mesh)
    } else if let Some(f) = &m.caraballeda {
        let p = fan_params(f);
        let mesh = generate::caraballeda_fan(&p).map_err(|e| gen_err("mesh.caraballeda", e))?;
        (MeshSource::Caraballeda(p), mesh)
    } else {
        return Err(cx.err("mesh", "no mesh given"));
    };
    if let Some(names) = &m.tag_names {
        let used = mesh.tag_counts();
        for (name, tag) in names {
            if !used.contains_key(tag) {
                return Err(cx.err(
                    &format!("mesh.tag_names.{name}"),
                    format!(
                        "tag {tag} is not on any boundary edge of the mesh (tags used: {:?})",
                        used.keys().collect::<Vec<_>>()
                    ),
                ));
            }
            if let Some(old) = mesh.tag_names.get(tag) {
                if old != name {
                    return Err(cx.err(
                        &format!("mesh.tag_names.{name}"),
                        format!("tag {tag} is already named `{old}` by the mesh"),
                    ));
                }
            }
        }
        mesh.name_tags(names);
    }
    Ok((src, mesh))
}

/// The kernel's numbering of the mesh: `[mesh] renumber`, by default reverse
/// Cuthill–McKee for a mesh read from a file and the generator's own (already
/// structured) numbering for a generated one.
pub(super) fn resolve_numbering(m: &MeshKeys, src: &MeshSource, mesh: &HostMesh) -> Numbering {
    let how = m.renumber.unwrap_or(match src {
        MeshSource::File(_) => Renumbering::Rcm,
        _ => Renumbering::None,
    });
    Numbering::of(mesh, how)
}

fn strip_params(s: &StripKeys) -> StripParams {
    let d = SideTags::default();
    StripParams {
        x0: s.x0,
        y0: s.y0,
        lx: s.lx,
        ly: s.ly,
        nx: s.nx,
        ny: s.ny,
        tags: SideTags {
            left: s.left.clone().unwrap_or(d.left),
            right: s.right.clone().unwrap_or(d.right),
            bottom: s.bottom.clone().unwrap_or(d.bottom),
            top: s.top.clone().unwrap_or(d.top),
        },
    }
}

fn flume_params(f: &FlumeKeys) -> FlumeParams {
    let d = FlumeParams::default();
    FlumeParams {
        slope_deg: f.slope_deg,
        h: f.h,
        channel_length: f.channel_length.unwrap_or(d.channel_length),
        channel_width: f.channel_width.unwrap_or(d.channel_width),
        reservoir_length: f.reservoir_length.unwrap_or(d.reservoir_length),
        platform_length: f.platform_length.unwrap_or(d.platform_length),
        platform_width: f.platform_width.unwrap_or(d.platform_width),
        platform_edges: match f.platform_edges {
            Some(EdgesName::Wall) => PlatformEdges::Wall,
            _ => PlatformEdges::Open,
        },
        lengths_along_bed: f.lengths_along_bed.unwrap_or(false),
    }
}

fn fan_params(f: &FanKeys) -> FanParams {
    let d = FanParams::default();
    FanParams {
        length: f.length.unwrap_or(d.length),
        width: f.width.unwrap_or(d.width),
        h: f.h.unwrap_or(d.h),
        central_slope_deg: f.central_slope_deg.unwrap_or(d.central_slope_deg),
        channel_slope_deg: f.channel_slope_deg.unwrap_or(d.channel_slope_deg),
        channel_angle_deg: f.channel_angle_deg.unwrap_or(d.channel_angle_deg),
        channel_width: f.channel_width.unwrap_or(d.channel_width),
        apex_depth: f.apex_depth.unwrap_or(d.apex_depth),
        channel_depth: f.channel_depth.unwrap_or(d.channel_depth),
        taper_length: f.taper_length.unwrap_or(d.taper_length),
        bank_slope: f.bank_slope.unwrap_or(d.bank_slope),
        inflow_width: f.inflow_width.unwrap_or(d.inflow_width),
        rim_height: f.rim_height.unwrap_or(d.rim_height),
        rim_width: f.rim_width.unwrap_or(d.rim_width),
    }
}

/// Applies `[topography]` to the mesh (absent: the mesh keeps its z).
pub(super) fn resolve_topography(
    cx: &Ctx<'_>,
    t: Option<&TopographyKeys>,
    src: &MeshSource,
    mesh: &mut HostMesh,
) -> Result<()> {
    let Some(t) = t else { return Ok(()) };
    let k = "topography";
    let topo = match t {
        TopographyKeys::Mesh => Topography::Nodal,
        TopographyKeys::Plane(p) => Topography::Plane {
            z0: p.z0.unwrap_or(0.0),
            dzdx: p.dzdx.unwrap_or(0.0),
            dzdy: p.dzdy.unwrap_or(0.0),
        },
        TopographyKeys::Piecewise(p) => {
            let x = p.x.clone().ok_or_else(|| {
                cx.err(
                    "topography.x",
                    "kind = \"piecewise\" needs the breakpoints `x` (m)",
                )
            })?;
            let fall = match (&p.fall, &p.slope_deg) {
                (Some(f), None) => f.clone(),
                (None, Some(a)) => a.iter().map(|d| libm::tan(d.to_radians())).collect(),
                _ => return Err(cx.err(
                    "topography.fall",
                    "give exactly one of `fall` (m/m) or `slope_deg` (degrees), one per interval",
                )),
            };
            Topography::PiecewiseX {
                x,
                fall,
                z_end: p.z_end.unwrap_or(0.0),
            }
        }
        TopographyKeys::Asc(a) => {
            let f = a.file.as_ref().ok_or_else(|| {
                cx.err("topography.file", "kind = \"asc\" needs the raster `file`")
            })?;
            Topography::Grid(read_asc(&cx.path(f))?)
        }
        TopographyKeys::Geotiff(a) => {
            let f = a.file.as_ref().ok_or_else(|| {
                cx.err(
                    "topography.file",
                    "kind = \"geotiff\" needs the raster `file`",
                )
            })?;
            Topography::Grid(crate::geotiff::read_geotiff(&cx.path(f))?)
        }
    };
    if !matches!(topo, Topography::Nodal)
        && matches!(src, MeshSource::Flume(_) | MeshSource::Caraballeda(_))
    {
        return Err(cx.err(k, "the flume and caraballeda generators set their own bed: use kind = \"mesh\" or omit [topography]"));
    }
    topo.validate(cx.file, k)?;
    topo.apply(mesh)
}
