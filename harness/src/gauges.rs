//! Depth time series at gauges against measured series: the `debrisflow gauges`
//! report, for laboratory cases such as the isolated-building dam break
//! (`fixtures/cases/soares_frazao.toml`, docs/validation.md).
//!
//! The model series are a run directory's `probes.csv` (columns `t` and `NAME_h`, m, one
//! row per output time); the measured ones a text table with a time column and one
//! column per gauge. Per gauge, over the window where both series exist
//! ([`common_window`]):
//!
//! | figure | definition |
//! |---|---|
//! | RMS error, m | `sqrt(mean_j (h_model(t_j) − h_meas(t_j))²)` over the measured instants t_j in the window, the model interpolated linearly in time ([`Series::at`], [`rms_error`]) |
//! | arrival time, s | the first time the depth differs from its value at the window's start by `rise` m or more (rising or falling), interpolated linearly between the samples that bracket the crossing ([`arrival_time`]); its error is model − measured |
//! | peak, m | the largest depth of each series' own samples in the window ([`peak`]); its error is model − measured |
//!
//! The mean RMS is the plain mean over the gauges. The series are compared as they are:
//! a gauge that reads 0 before the bore while the model holds a thin initial layer
//! counts that layer as error, which is why arrival times use a change from the
//! starting value rather than a fixed depth.

use crate::error::{read_text, InputError, Result};
use crate::output::chart::{self, Figure, Mark, Panel};
use crate::output::picture::BLACK;
use std::fmt::Write as _;
use std::path::Path;

/// Depth rise (or fall) that counts as arrival by default, m.
pub const DEFAULT_ARRIVAL_RISE_M: f64 = 0.01;

/// A time series: times t (s, strictly increasing) and depths h (m, NaN = no reading).
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Times, s.
    pub t: Vec<f64>,
    /// Depths, m.
    pub h: Vec<f64>,
}

impl Series {
    /// A series from its samples; `t` strictly increasing and as long as `h`.
    pub fn new(t: Vec<f64>, h: Vec<f64>) -> Self {
        Series { t, h }
    }

    /// Time span `(first, last)` of the samples, s; `None` when empty.
    pub fn span(&self) -> Option<(f64, f64)> {
        Some((*self.t.first()?, *self.t.last()?))
    }

    /// Depth at time `t` (s), linear between the bracketing samples; `None` outside the
    /// span or where a bracketing sample is NaN.
    pub fn at(&self, t: f64) -> Option<f64> {
        let (t0, t1) = self.span()?;
        if !(t >= t0 && t <= t1) {
            return None;
        }
        // First sample at or after t.
        let k = self.t.partition_point(|&s| s < t);
        let v = if self.t[k] == t || k == 0 {
            self.h[k]
        } else {
            let (ta, tb) = (self.t[k - 1], self.t[k]);
            let (ha, hb) = (self.h[k - 1], self.h[k]);
            ha + (hb - ha) * ((t - ta) / (tb - ta))
        };
        v.is_finite().then_some(v)
    }

    /// The samples with `window.0 <= t <= window.1`.
    fn in_window(&self, window: (f64, f64)) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.t
            .iter()
            .zip(&self.h)
            .map(|(&t, &h)| (t, h))
            .filter(move |&(t, _)| t >= window.0 && t <= window.1)
    }
}

/// The window where both series have samples, s; `None` when they do not overlap.
pub fn common_window(a: &Series, b: &Series) -> Option<(f64, f64)> {
    let (a0, a1) = a.span()?;
    let (b0, b1) = b.span()?;
    let w = (a0.max(b0), a1.min(b1));
    (w.0 <= w.1).then_some(w)
}

/// RMS of model − measured at the measured instants in `window` (m), with the number of
/// instants used; `None` when no instant has both values.
pub fn rms_error(model: &Series, measured: &Series, window: (f64, f64)) -> Option<(f64, usize)> {
    let (mut sum, mut n) = (0.0, 0usize);
    for (t, hm) in measured.in_window(window) {
        if let (true, Some(hs)) = (hm.is_finite(), model.at(t)) {
            sum += (hs - hm) * (hs - hm);
            n += 1;
        }
    }
    (n > 0).then(|| ((sum / n as f64).sqrt(), n))
}

/// First time (s) in `window` at which the depth differs from its first value in the
/// window by at least `rise` m, interpolated linearly between the two samples that
/// bracket the crossing; `None` if it never does.
pub fn arrival_time(s: &Series, window: (f64, f64), rise: f64) -> Option<f64> {
    let mut samples = s.in_window(window).filter(|(_, h)| h.is_finite());
    let (mut tp, h0) = samples.next()?;
    let mut hp = h0;
    for (t, h) in samples {
        let d = h - h0;
        if d.abs() >= rise {
            let level = h0 + rise.copysign(d);
            return Some(tp + (t - tp) * ((level - hp) / (h - hp)));
        }
        (tp, hp) = (t, h);
    }
    None
}

/// The largest depth among the samples in `window`, as `(t, h)` (s, m); the earliest
/// sample wins a tie. `None` when the window holds no finite sample.
pub fn peak(s: &Series, window: (f64, f64)) -> Option<(f64, f64)> {
    s.in_window(window).filter(|(_, h)| h.is_finite()).fold(
        None,
        |best: Option<(f64, f64)>, (t, h)| match best {
            Some((_, hb)) if hb >= h => best,
            _ => Some((t, h)),
        },
    )
}

/// A gauge: name and plan position (m, in the frame of the gauge file).
#[derive(Clone, Debug, PartialEq)]
pub struct Gauge {
    /// Name, the column of the measured file and the probe of the run.
    pub name: String,
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
}

/// The figures of one gauge (`None`: not defined, e.g. no arrival within the window).
#[derive(Clone, Debug, PartialEq)]
pub struct GaugeErrors {
    /// The gauge.
    pub gauge: Gauge,
    /// Window compared, s.
    pub window: (f64, f64),
    /// RMS of model − measured, m, and the number of measured instants.
    pub rms: Option<(f64, usize)>,
    /// Measured arrival time, s.
    pub arrival_measured: Option<f64>,
    /// Model arrival time, s.
    pub arrival_model: Option<f64>,
    /// Measured peak (t s, h m).
    pub peak_measured: Option<(f64, f64)>,
    /// Model peak (t s, h m).
    pub peak_model: Option<(f64, f64)>,
}

impl GaugeErrors {
    /// Arrival time error, model − measured, s.
    pub fn arrival_error(&self) -> Option<f64> {
        Some(self.arrival_model? - self.arrival_measured?)
    }

    /// Peak depth error, model − measured, m.
    pub fn peak_error(&self) -> Option<f64> {
        Some(self.peak_model?.1 - self.peak_measured?.1)
    }
}

/// Compares one gauge's series; `rise` (m) defines arrival ([`arrival_time`]).
pub fn compare(gauge: &Gauge, model: &Series, measured: &Series, rise: f64) -> GaugeErrors {
    let window = common_window(model, measured).unwrap_or((f64::NAN, f64::NAN));
    GaugeErrors {
        gauge: gauge.clone(),
        window,
        rms: rms_error(model, measured, window),
        arrival_measured: arrival_time(measured, window, rise),
        arrival_model: arrival_time(model, window, rise),
        peak_measured: peak(measured, window),
        peak_model: peak(model, window),
    }
}

/// Mean of the gauges' RMS errors (m) over the gauges that have one.
pub fn mean_rms(rows: &[GaugeErrors]) -> Option<f64> {
    let v: Vec<f64> = rows.iter().filter_map(|r| r.rms.map(|x| x.0)).collect();
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

/// Splits a line at tabs when it has any (empty fields kept, as gaps), else at commas,
/// else at runs of white space.
fn fields(line: &str) -> Vec<&str> {
    if line.contains('\t') {
        line.split('\t').map(str::trim).collect()
    } else if line.contains(',') {
        line.split(',').map(str::trim).collect()
    } else {
        line.split_whitespace().collect()
    }
}

/// Parses a number cell: empty means no reading (NaN).
fn cell(s: &str) -> std::result::Result<f64, ()> {
    if s.is_empty() {
        Ok(f64::NAN)
    } else {
        s.parse().map_err(|_| ())
    }
}

/// A table of series sharing one time column: the column names and their series.
pub type SeriesTable = Vec<(String, Series)>;

/// Reads a measured table: the first line names the columns (the first, time in s, may
/// be unnamed), further lines before the first numeric row are headers (units) and are
/// skipped, then rows `t h1 h2 …` (tab, comma or space separated; an empty tab-separated
/// cell is a gap). Times must increase strictly.
pub fn read_measured(path: &Path) -> Result<SeriesTable> {
    let text = read_text(path)?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, head) = lines
        .next()
        .ok_or_else(|| InputError::file(path, "empty: expected a header line of gauge names"))?;
    let names: Vec<String> = fields(head).iter().skip(1).map(|s| s.to_string()).collect();
    if names.is_empty() {
        return Err(InputError::line(
            path,
            1,
            "expected the gauge names after the time column",
        ));
    }
    let mut t = Vec::new();
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    for (i, line) in lines {
        let f = fields(line);
        let Ok(ti) = cell(f[0]) else {
            if t.is_empty() {
                continue; // a units line
            }
            return Err(InputError::line(
                path,
                i + 1,
                format!("expected a time in s, found `{}`", f[0]),
            ));
        };
        if !ti.is_finite() || t.last().is_some_and(|&p| ti <= p) {
            return Err(InputError::line(
                path,
                i + 1,
                "times must be finite and increase strictly",
            ));
        }
        if f.len() > names.len() + 1 {
            return Err(InputError::line(
                path,
                i + 1,
                format!(
                    "expected at most {} columns, found {}",
                    names.len() + 1,
                    f.len()
                ),
            ));
        }
        t.push(ti);
        for (k, col) in cols.iter_mut().enumerate() {
            let v = match f.get(k + 1) {
                Some(s) => cell(s).map_err(|_| {
                    InputError::line(
                        path,
                        i + 1,
                        format!("column {}: expected a depth in m, found `{s}`", names[k]),
                    )
                })?,
                None => f64::NAN,
            };
            col.push(v);
        }
    }
    if t.is_empty() {
        return Err(InputError::file(path, "no data rows"));
    }
    Ok(names
        .into_iter()
        .zip(cols)
        .map(|(n, h)| (n, Series::new(t.clone(), h)))
        .collect())
}

/// Reads gauge positions: rows `NAME x y` (m; tab, comma or space separated); lines
/// whose second and third fields are not numbers (headers) are skipped.
pub fn read_gauges(path: &Path) -> Result<Vec<Gauge>> {
    let text = read_text(path)?;
    let mut out: Vec<Gauge> = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let f = fields(line);
        if f.len() < 3 {
            if !line.trim().is_empty() {
                return Err(InputError::line(path, i + 1, "expected `NAME x y`"));
            }
            continue;
        }
        let (Ok(x), Ok(y)) = (f[1].parse::<f64>(), f[2].parse::<f64>()) else {
            continue;
        };
        if out.iter().any(|g| g.name == f[0]) {
            return Err(InputError::line(
                path,
                i + 1,
                format!("gauge `{}` listed twice", f[0]),
            ));
        }
        out.push(Gauge {
            name: f[0].to_string(),
            x,
            y,
        });
    }
    if out.is_empty() {
        return Err(InputError::file(path, "no gauge rows `NAME x y`"));
    }
    Ok(out)
}

/// Reads the depth series `NAME_h` of every probe in a run's `probes.csv`.
pub fn read_probes(path: &Path) -> Result<SeriesTable> {
    let text = read_text(path)?;
    let mut lines = text.lines();
    let head: Vec<&str> = lines
        .next()
        .ok_or_else(|| InputError::file(path, "empty: expected the header `t,NAME_h,…`"))?
        .split(',')
        .collect();
    if head.first() != Some(&"t") {
        return Err(InputError::line(path, 1, "expected the first column `t`"));
    }
    let depth_cols: Vec<(usize, String)> = head
        .iter()
        .enumerate()
        .filter_map(|(k, c)| c.strip_suffix("_h").map(|n| (k, n.to_string())))
        .collect();
    let mut t = Vec::new();
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); depth_cols.len()];
    for (i, line) in lines.enumerate().filter(|(_, l)| !l.is_empty()) {
        let f: Vec<&str> = line.split(',').collect();
        let num = |k: usize| -> Result<f64> {
            f.get(k).and_then(|s| s.parse::<f64>().ok()).ok_or_else(|| {
                InputError::line(
                    path,
                    i + 2,
                    format!("column {}: expected a number", head[k]),
                )
            })
        };
        let ti = num(0)?;
        if t.last().is_some_and(|&p| ti <= p) {
            return Err(InputError::line(
                path,
                i + 2,
                "times must increase strictly",
            ));
        }
        t.push(ti);
        for (col, (k, _)) in cols.iter_mut().zip(&depth_cols) {
            col.push(num(*k)?);
        }
    }
    Ok(depth_cols
        .into_iter()
        .zip(cols)
        .map(|((_, n), h)| (n, Series::new(t.clone(), h)))
        .collect())
}

/// Each gauge of `gauges` with its model series (from `RUN_DIR/probes.csv`) and its
/// measured one (from `measured`).
pub fn paired_series(
    run_dir: &Path,
    measured: &Path,
    gauges: &Path,
) -> Result<Vec<(Gauge, Series, Series)>> {
    let probes_path = run_dir.join("probes.csv");
    let probes = read_probes(&probes_path)?;
    let meas = read_measured(measured)?;
    let list = read_gauges(gauges)?;
    let find = |table: &SeriesTable, name: &str, file: &Path, what: &str| {
        table
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, s)| s.clone())
            .ok_or_else(|| InputError::file(file, format!("no {what} for gauge `{name}`")))
    };
    list.into_iter()
        .map(|g| {
            let model = find(&probes, &g.name, &probes_path, "column `NAME_h`")?;
            let m = find(&meas, &g.name, measured, "column")?;
            Ok((g, model, m))
        })
        .collect()
}

/// The figures of every gauge of `gauges`, taking the model series from
/// `RUN_DIR/probes.csv` and the measured ones from `measured`.
pub fn report(
    run_dir: &Path,
    measured: &Path,
    gauges: &Path,
    rise: f64,
) -> Result<Vec<GaugeErrors>> {
    Ok(paired_series(run_dir, measured, gauges)?
        .iter()
        .map(|(g, model, m)| compare(g, model, m, rise))
        .collect())
}

/// The gauges chart: one panel per gauge, depth against time, the model a line and the
/// measured series a thin line (its gaps break it).
pub fn figure(pairs: &[(Gauge, Series, Series)]) -> Figure {
    let pts = |s: &Series| s.t.iter().copied().zip(s.h.iter().copied()).collect();
    Figure {
        title: "Depth at the gauges, model against measured".into(),
        panels: pairs
            .iter()
            .map(|(g, model, m)| Panel {
                title: format!("{} at ({}, {}) m", g.name, g.x, g.y),
                x_label: "t (s)".into(),
                y_label: "h (m)".into(),
                log_x: false,
                log_y: false,
                series: vec![
                    chart::Series {
                        label: "measured".into(),
                        points: pts(m),
                        colour: BLACK,
                        mark: Mark::ThinLine,
                    },
                    chart::Series::line("model", pts(model), 0),
                ],
            })
            .collect(),
        panel_px: (420, 280),
    }
}

fn opt(v: Option<f64>, scale: f64, digits: usize) -> String {
    v.map_or("—".to_string(), |x| format!("{:.*}", digits, x * scale))
}

/// The report as a markdown table (cm for depths, s for times) with the mean RMS.
pub fn markdown(rows: &[GaugeErrors]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| gauge | x m | y m | RMS cm | arrival measured s | arrival model s | arrival error s | peak measured cm | peak model cm | peak error cm |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {:.2} | {:.2} | {} | {} | {} | {} | {} | {} | {} |",
            r.gauge.name,
            r.gauge.x,
            r.gauge.y,
            opt(r.rms.map(|x| x.0), 100.0, 2),
            opt(r.arrival_measured, 1.0, 2),
            opt(r.arrival_model, 1.0, 2),
            opt(r.arrival_error(), 1.0, 2),
            opt(r.peak_measured.map(|p| p.1), 100.0, 2),
            opt(r.peak_model.map(|p| p.1), 100.0, 2),
            opt(r.peak_error(), 100.0, 2),
        );
    }
    let _ = writeln!(
        s,
        "\nmean RMS over {} gauges: {} cm",
        rows.len(),
        opt(mean_rms(rows), 100.0, 2)
    );
    s
}

/// `debrisflow gauges`: prints the report and, with `plot`, writes the chart of
/// [`figure`] there; exit 0, or 2 on bad input.
pub fn cli(
    run_dir: &Path,
    measured: &Path,
    gauges: &Path,
    rise: f64,
    plot: Option<&Path>,
) -> std::process::ExitCode {
    use std::process::ExitCode;
    if !(rise > 0.0 && rise.is_finite()) {
        eprintln!("error: --arrival-rise must be a positive depth in m, found {rise}");
        return ExitCode::from(2);
    }
    if !crate::output::is_complete(run_dir) {
        eprintln!(
            "warning: {} has no COMPLETE marker: the run stopped early",
            run_dir.display()
        );
    }
    match report(run_dir, measured, gauges, rise) {
        Ok(rows) => {
            if let Some(w) = rows.first().map(|r| r.window) {
                crate::outln!(
                    "{}: depth at the gauges against {}, window {:.2}-{:.2} s, arrival = change of {} m",
                    run_dir.display(),
                    measured.display(),
                    w.0,
                    w.1,
                    rise
                );
            }
            print!("{}", markdown(&rows));
            if let Some(png) = plot {
                let drawn = paired_series(run_dir, measured, gauges)
                    .map_err(|e| e.to_string())
                    .and_then(|p| chart::draw_figure(&figure(&p)))
                    .and_then(|f| f.picture.write(png).map_err(|e| e.to_string()));
                if let Err(e) = drawn {
                    eprintln!("error: {e}");
                    return ExitCode::from(2);
                }
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
