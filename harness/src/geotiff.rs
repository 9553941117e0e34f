//! GeoTIFF rasters: a single-band grid with its georeferencing, read into and written
//! from the same [`AscGrid`] as the ESRI ASCII grids.
//!
//! # What is read
//! One image (the first), one sample per pixel, of 8-, 16-, 32- or 64-bit integers or 32-
//! or 64-bit floats, in strips or tiles, uncompressed, LZW or deflate. The georeferencing
//! is the pair of tags ModelPixelScale (33550: x and y size of a pixel, m) and
//! ModelTiepoint (33922: a raster point (I, J) and the model point (X, Y) it sits on);
//! the pixels must be square (|sx − sy| ≤ 1e-9 sx) and the image unrotated
//! (ModelTransformation, 34264, is refused). The GeoKeyDirectory (34735) is optional;
//! when present, a geographic model (degrees, GTModelTypeGeoKey = 2) is refused, since
//! the solver works in metres, and RasterPixelIsPoint is honoured (the tie point is then
//! a pixel centre). The no-data value is the GDAL_NODATA tag (42113, ASCII); without it
//! [`DEFAULT_NODATA`] stands for gaps. For 32-bit floats the no-data value is compared in
//! f32 (GDAL writes it in decimal), and matching cells hold the f64 no-data value.
//!
//! The file is read whole through [`read_bounded_bytes`] (at most [`MAX_INPUT_BYTES`]);
//! the image may hold at most [`MAX_GRID_CELLS`] pixels, and no more decoded bytes than
//! the file's length (uncompressed) or 2048 times it (compressed), both checked from its
//! header before any pixel is decoded; the decoder's own buffers are bounded
//! ([`decoder_limits`]).
//! Any malformed, truncated or unsupported file is an [`InputError`] naming it.
//!
//! # What is written
//! 64-bit float samples (so a grid's values come back bit for bit), uncompressed strips
//! of at most [`STRIP_BYTES`], the pixel scale, one tie point at the centre of the
//! lower-left pixel (raster point (0.5, nrows − 0.5), model point the grid's
//! `x_center`, `y_center`, so that the georeferencing, too, reads back bit for bit), the
//! GeoKeys of a projected model in metres with area pixels (the EPSG code of the
//! projected CRS when given, else user-defined), and GDAL_NODATA.

use crate::error::{InputError, Result};
use crate::input_file::{read_bounded_bytes, try_reserve, MAX_INPUT_BYTES};
use crate::topo::{AscGrid, DEFAULT_NODATA, MAX_GRID_CELLS};
use std::io::Cursor;
use std::path::Path;
use tiff::decoder::{Decoder, DecodingResult, Limits};
use tiff::encoder::{colortype, TiffEncoder};
use tiff::tags::Tag;

/// ModelPixelScaleTag.
const TAG_PIXEL_SCALE: u16 = 33550;
/// ModelTiepointTag.
const TAG_TIEPOINT: u16 = 33922;
/// ModelTransformationTag (an affine map; refused on read).
const TAG_TRANSFORMATION: u16 = 34264;
/// GeoKeyDirectoryTag.
const TAG_GEOKEYS: u16 = 34735;
/// GDAL_NODATA (ASCII).
const TAG_NODATA: u16 = 42113;

/// GTModelTypeGeoKey: 1 projected, 2 geographic.
const KEY_MODEL_TYPE: u16 = 1024;
/// GTRasterTypeGeoKey: 1 PixelIsArea, 2 PixelIsPoint.
const KEY_RASTER_TYPE: u16 = 1025;
/// ProjectedCSTypeGeoKey: an EPSG code, or 32767 for user-defined.
const KEY_PROJECTED_CRS: u16 = 3072;
/// ProjLinearUnitsGeoKey: 9001 is the metre.
const KEY_LINEAR_UNITS: u16 = 3076;
/// "User-defined" in a GeoKey.
const USER_DEFINED: u16 = 32767;
/// EPSG unit code of the metre.
const UNIT_METRE: u16 = 9001;

/// Largest ratio of decoded to compressed bytes believed (deflate's limit is about
/// 1032; LZW's is of the same order for real data).
const MAX_COMPRESSION_RATIO: u128 = 2048;

/// Largest strip written, bytes.
pub const STRIP_BYTES: usize = 64 << 10;

/// The georeferencing besides the grid: the EPSG code of the projected CRS, if known.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct Crs {
    /// EPSG code of a projected CRS in metres (e.g. 32619, UTM zone 19N), or `None` for
    /// a local, user-defined one.
    pub epsg: Option<u16>,
}

/// Reads a GeoTIFF raster (see the module doc).
pub fn read_geotiff(path: &Path) -> Result<AscGrid> {
    let bytes = read_bounded_bytes(path, MAX_INPUT_BYTES)?;
    parse_geotiff(path, &bytes).map(|(g, _)| g)
}

/// Whether `bytes` start like a TIFF file (`II*\0` or `MM\0*`, or BigTIFF's 43).
pub fn is_tiff(bytes: &[u8]) -> bool {
    matches!(
        bytes.get(..4),
        Some([b'I', b'I', 42 | 43, 0]) | Some([b'M', b'M', 0, 42 | 43])
    )
}

/// The decoder's limits: a decoded image of at most [`MAX_GRID_CELLS`] 64-bit samples,
/// tag values of at most 1 MiB.
pub fn decoder_limits() -> Limits {
    let mut l = Limits::default();
    l.decoding_buffer_size = MAX_GRID_CELLS * 8;
    l.ifd_value_size = 1 << 20;
    l
}

/// Parses the bytes of a GeoTIFF raster; `path` names it in errors. Returns the grid
/// (with `path` as its file) and its CRS.
pub fn parse_geotiff(path: &Path, bytes: &[u8]) -> Result<(AscGrid, Crs)> {
    let bad = |what: &str, e: tiff::TiffError| {
        InputError::file(path, format!("not a readable GeoTIFF ({what}): {e}"))
    };
    if !is_tiff(bytes) {
        return Err(InputError::file(
            path,
            "not a TIFF file (expected `II*` or `MM*` at the start)",
        ));
    }
    let mut dec = Decoder::new(Cursor::new(bytes))
        .map_err(|e| bad("header", e))?
        .with_limits(decoder_limits());
    let (w, h) = dec.dimensions().map_err(|e| bad("dimensions", e))?;
    let (ncols, nrows) = (w as usize, h as usize);
    if ncols == 0 || nrows == 0 {
        return Err(InputError::file(path, "the image has no pixels"));
    }
    let cells = ncols
        .checked_mul(nrows)
        .filter(|&n| n <= MAX_GRID_CELLS)
        .ok_or_else(|| {
            InputError::file(
                path,
                format!(
                    "{ncols} × {nrows} pixels is more than the limit of {MAX_GRID_CELLS} cells"
                ),
            )
        })?;
    let spp = dec
        .find_tag_unsigned::<u16>(Tag::SamplesPerPixel)
        .map_err(|e| bad("SamplesPerPixel", e))?
        .unwrap_or(1);
    if spp != 1 {
        return Err(InputError::file(
            path,
            format!("expected one band (SamplesPerPixel 1), found {spp}"),
        ));
    }
    let compressed = dec
        .find_tag_unsigned::<u16>(Tag::Compression)
        .map_err(|e| bad("Compression", e))?
        .is_some_and(|c| c != 1);
    let bits = dec
        .find_tag_unsigned::<u16>(Tag::BitsPerSample)
        .map_err(|e| bad("BitsPerSample", e))?
        .unwrap_or(1);
    // What the pixels decode to may not exceed what the file can hold: its own length
    // uncompressed, [`MAX_COMPRESSION_RATIO`] times it compressed. So a small file that
    // claims a large image is refused before the decoder allocates for it.
    let decoded = cells as u128 * u128::from(bits).div_ceil(8);
    let room = bytes.len() as u128 * if compressed { MAX_COMPRESSION_RATIO } else { 1 };
    if decoded > room {
        return Err(InputError::file(
            path,
            format!(
                "{ncols} × {nrows} pixels of {bits} bits are more than the file's {} bytes can hold (truncated?)",
                bytes.len()
            ),
        ));
    }
    let geo = georeferencing(path, &mut dec)?;
    let nodata = match dec.find_tag(Tag::Unknown(TAG_NODATA)) {
        Ok(Some(v)) => parse_nodata(path, v)?,
        Ok(None) => DEFAULT_NODATA,
        Err(e) => return Err(bad("GDAL_NODATA", e)),
    };
    let mut data: Vec<f64> = Vec::new();
    try_reserve(&mut data, cells, path)?;
    let image = dec.read_image().map_err(|e| bad("pixels", e))?;
    samples_to_f64(image, nodata, &mut data);
    if data.len() != cells {
        return Err(InputError::file(
            path,
            format!(
                "expected {cells} samples ({ncols} × {nrows}), the image holds {}",
                data.len()
            ),
        ));
    }
    let (sx, sy) = geo.scale;
    let (ti, tj, tx, ty) = geo.tie;
    // Raster point (I, J) lies at (X, Y); the centre of the lower-left pixel is raster
    // point (0.5, nrows − 0.5) for area pixels and (0, nrows − 1) for point pixels.
    let (ci, cj) = if geo.point_pixels {
        (0.0, nrows as f64 - 1.0)
    } else {
        (0.5, nrows as f64 - 0.5)
    };
    let x_center = tx + (ci - ti) * sx;
    let y_center = ty - (cj - tj) * sy;
    if !(x_center.is_finite() && y_center.is_finite()) {
        return Err(InputError::file(
            path,
            "the georeferencing puts the raster at a non-finite position",
        ));
    }
    Ok((
        AscGrid {
            file: path.to_path_buf(),
            ncols,
            nrows,
            x_center,
            y_center,
            cellsize: sx,
            nodata,
            data,
        },
        Crs { epsg: geo.epsg },
    ))
}

/// The georeferencing tags of a GeoTIFF.
struct Georeferencing {
    /// Pixel size in x and y, m.
    scale: (f64, f64),
    /// Tie point: raster I, J and model X, Y.
    tie: (f64, f64, f64, f64),
    /// RasterPixelIsPoint.
    point_pixels: bool,
    /// EPSG code of the projected CRS.
    epsg: Option<u16>,
}

fn georeferencing(path: &Path, dec: &mut Decoder<Cursor<&[u8]>>) -> Result<Georeferencing> {
    let err = |m: String| InputError::file(path, m);
    let bad = |what: &str, e: tiff::TiffError| err(format!("not a readable GeoTIFF ({what}): {e}"));
    if dec
        .find_tag(Tag::Unknown(TAG_TRANSFORMATION))
        .map_err(|e| bad("ModelTransformation", e))?
        .is_some()
    {
        return Err(err(
            "a rotated or sheared raster (ModelTransformation tag) is not supported: warp it to a north-up grid first (e.g. gdalwarp)".into(),
        ));
    }
    let f64s = |dec: &mut Decoder<Cursor<&[u8]>>, tag: u16, name: &str| -> Result<Vec<f64>> {
        match dec.find_tag(Tag::Unknown(tag)) {
            Ok(Some(v)) => v.into_f64_vec().map_err(|e| bad(name, e)),
            Ok(None) => Err(err(format!(
                "no {name} tag ({tag}): the raster is not georeferenced"
            ))),
            Err(e) => Err(bad(name, e)),
        }
    };
    let scale = f64s(dec, TAG_PIXEL_SCALE, "ModelPixelScale")?;
    let tie = f64s(dec, TAG_TIEPOINT, "ModelTiepoint")?;
    if scale.len() < 2 || tie.len() < 6 {
        return Err(err(format!(
            "expected 3 ModelPixelScale values and 6 ModelTiepoint values, found {} and {}",
            scale.len(),
            tie.len()
        )));
    }
    let (sx, sy) = (scale[0], scale[1]);
    if !(sx.is_finite() && sy.is_finite() && sx > 0.0 && sy > 0.0) {
        return Err(err(format!(
            "the pixel size must be finite and > 0, found {sx:?} × {sy:?}"
        )));
    }
    if (sx - sy).abs() > 1e-9 * sx {
        return Err(err(format!(
            "the pixels are not square ({sx:?} × {sy:?} m): resample to square pixels first (e.g. gdalwarp -tr)"
        )));
    }
    if !tie[..5].iter().all(|v| v.is_finite()) {
        return Err(err("the tie point must be finite".into()));
    }
    let mut g = Georeferencing {
        scale: (sx, sy),
        tie: (tie[0], tie[1], tie[3], tie[4]),
        point_pixels: false,
        epsg: None,
    };
    let keys = match dec.find_tag(Tag::Unknown(TAG_GEOKEYS)) {
        Ok(Some(v)) => v.into_u16_vec().map_err(|e| bad("GeoKeyDirectory", e))?,
        Ok(None) => Vec::new(),
        Err(e) => return Err(bad("GeoKeyDirectory", e)),
    };
    // Header (version, revision, minor, count), then `count` entries of four shorts:
    // key, location (0: the value is the fourth short), count, value.
    for entry in keys.get(4..).unwrap_or(&[]).chunks_exact(4) {
        if entry[1] != 0 {
            continue;
        }
        match (entry[0], entry[3]) {
            (KEY_MODEL_TYPE, 2) => {
                return Err(err(
                    "the raster is in a geographic CRS (degrees): reproject it to a projected CRS in metres first (e.g. gdalwarp -t_srs EPSG:32619)".into(),
                ))
            }
            (KEY_RASTER_TYPE, 2) => g.point_pixels = true,
            (KEY_PROJECTED_CRS, code) if code != USER_DEFINED && code != 0 => {
                g.epsg = Some(code)
            }
            (KEY_LINEAR_UNITS, unit) if unit != UNIT_METRE && unit != USER_DEFINED => {
                return Err(err(format!(
                    "the projected CRS is in unit {unit} (EPSG), not metres (9001)"
                )))
            }
            _ => {}
        }
    }
    Ok(g)
}

/// The GDAL_NODATA value (decimal text; `nan` allowed).
fn parse_nodata(path: &Path, v: tiff::decoder::ifd::Value) -> Result<f64> {
    let text = match v {
        tiff::decoder::ifd::Value::Ascii(s) => s,
        _ => {
            return Err(InputError::file(
                path,
                "GDAL_NODATA (tag 42113) must be ASCII text",
            ))
        }
    };
    let t = text.trim_matches(|c: char| c.is_whitespace() || c == '\0');
    t.parse::<f64>().map_err(|_| {
        InputError::file(
            path,
            format!(
                "GDAL_NODATA (tag 42113): expected a number, found `{}`",
                crate::input_file::quote(t)
            ),
        )
    })
}

/// Appends the decoded samples to `out` as f64; 32-bit float cells equal (in f32) to
/// `nodata` become `nodata` exactly.
fn samples_to_f64(image: DecodingResult, nodata: f64, out: &mut Vec<f64>) {
    fn ext<T: Copy>(out: &mut Vec<f64>, v: &[T], f: impl Fn(T) -> f64) {
        out.extend(v.iter().map(|&s| f(s)));
    }
    match image {
        DecodingResult::F64(v) => ext(out, &v, |s| s),
        DecodingResult::F32(v) => {
            let nd = nodata as f32;
            ext(out, &v, |s| if s == nd { nodata } else { f64::from(s) })
        }
        DecodingResult::F16(v) => ext(out, &v, f64::from),
        DecodingResult::U8(v) => ext(out, &v, f64::from),
        DecodingResult::U16(v) => ext(out, &v, f64::from),
        DecodingResult::U32(v) => ext(out, &v, f64::from),
        DecodingResult::U64(v) => ext(out, &v, |s| s as f64),
        DecodingResult::I8(v) => ext(out, &v, f64::from),
        DecodingResult::I16(v) => ext(out, &v, f64::from),
        DecodingResult::I32(v) => ext(out, &v, f64::from),
        DecodingResult::I64(v) => ext(out, &v, |s| s as f64),
    }
}

/// The GeoKeyDirectory written: projected model, area pixels, the CRS, metres.
fn geokeys(crs: Crs) -> [u16; 20] {
    [
        1,
        1,
        0,
        4,
        KEY_MODEL_TYPE,
        0,
        1,
        1,
        KEY_RASTER_TYPE,
        0,
        1,
        1,
        KEY_PROJECTED_CRS,
        0,
        1,
        crs.epsg.unwrap_or(USER_DEFINED),
        KEY_LINEAR_UNITS,
        0,
        1,
        UNIT_METRE,
    ]
}

/// The bytes of `grid` as a GeoTIFF (see the module doc). Errors are the encoder's (a
/// grid too large for a classic TIFF's 4 GiB).
pub fn to_geotiff(grid: &AscGrid, crs: Crs) -> std::result::Result<Vec<u8>, String> {
    let fail = |e: tiff::TiffError| format!("cannot encode the GeoTIFF: {e}");
    let w = u32::try_from(grid.ncols).map_err(|_| "too many columns for a TIFF".to_string())?;
    let h = u32::try_from(grid.nrows).map_err(|_| "too many rows for a TIFF".to_string())?;
    let mut buf = Cursor::new(Vec::new());
    {
        let mut enc = TiffEncoder::new(&mut buf).map_err(fail)?;
        let mut img = enc
            .new_image::<colortype::Gray64Float>(w, h)
            .map_err(fail)?;
        let rows = (STRIP_BYTES / (8 * grid.ncols.max(1))).clamp(1, grid.nrows.max(1));
        img.rows_per_strip(rows as u32).map_err(fail)?;
        let cs = grid.cellsize;
        let tie = [
            0.5,
            grid.nrows as f64 - 0.5,
            0.0,
            grid.x_center,
            grid.y_center,
            0.0,
        ];
        let d = img.encoder();
        d.write_tag(Tag::Unknown(TAG_PIXEL_SCALE), &[cs, cs, 0.0][..])
            .map_err(fail)?;
        d.write_tag(Tag::Unknown(TAG_TIEPOINT), &tie[..])
            .map_err(fail)?;
        d.write_tag(Tag::Unknown(TAG_GEOKEYS), &geokeys(crs)[..])
            .map_err(fail)?;
        let nodata = format!("{:?}", grid.nodata);
        d.write_tag(Tag::Unknown(TAG_NODATA), nodata.as_str())
            .map_err(fail)?;
        img.write_data(&grid.data).map_err(fail)?;
    }
    Ok(buf.into_inner())
}
