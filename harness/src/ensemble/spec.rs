//! The ensemble file (TOML, documented in `docs/ensembles.md`): the base scene, the
//! uncertain inputs with their distributions, the sampling and what to aggregate; and the
//! members' scenes, the base scene's text with each sampled value set at its dotted key.

use super::sample::{self, SplitMix64};
use crate::error::{InputError, Result};
use crate::scene::{Precision, Scene};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Largest number of members.
pub const MAX_MEMBERS: usize = 100_000;

/// The file as written.
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct SpecFile {
    name: Option<String>,
    base: PathBuf,
    members: usize,
    #[serde(default)]
    sampling: SamplingFile,
    until: Option<f64>,
    precision: Option<String>,
    checkpoint_every: Option<f64>,
    #[serde(default)]
    input: Vec<Input>,
    #[serde(default)]
    aggregate: Aggregate,
}

#[derive(Deserialize, Debug, Default)]
#[serde(deny_unknown_fields)]
struct SamplingFile {
    #[serde(default)]
    method: Method,
    #[serde(default)]
    seed: u64,
}

/// How the unit hypercube is filled.
#[derive(Deserialize, Debug, Default, Clone, Copy, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Latin hypercube ([`sample::latin_hypercube`]).
    #[default]
    LatinHypercube,
    /// Independent uniforms ([`sample::monte_carlo`]).
    MonteCarlo,
}

/// One uncertain input: a numeric scene key and its distribution.
#[derive(Deserialize, Debug, Clone, PartialEq)]
pub struct Input {
    /// Dotted path of the key in the base scene (`fluid.cv`, `boundary.0.q_scale`: an
    /// integer segment indexes an array).
    pub key: String,
    /// The distribution.
    #[serde(flatten)]
    pub distribution: Distribution,
}

/// A distribution of an input.
#[derive(Deserialize, Debug, Clone, PartialEq)]
#[serde(tag = "distribution", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Distribution {
    /// Uniform on [min, max].
    Uniform {
        /// Lower end.
        min: f64,
        /// Upper end.
        max: f64,
    },
    /// Normal.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation (> 0).
        sd: f64,
    },
    /// Log-normal: `exp(ln(median) + sigma·Z)`.
    LogNormal {
        /// Median (> 0).
        median: f64,
        /// Standard deviation of the logarithm (> 0).
        sigma: f64,
    },
    /// One of `values`, with probabilities proportional to `weights` (equal if absent).
    Discrete {
        /// The values.
        values: Vec<f64>,
        /// Their weights (≥ 0, not all 0).
        weights: Option<Vec<f64>>,
    },
    /// Member k takes `values[k]` (one value per member; not sampled).
    List {
        /// The values.
        values: Vec<f64>,
    },
}

/// What to aggregate over the members.
#[derive(Deserialize, Debug, Clone, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Aggregate {
    /// Depth thresholds d of P[max depth > d], m.
    #[serde(default)]
    pub depth_m: Vec<f64>,
    /// Speed thresholds v of P[max speed > v], m/s.
    #[serde(default)]
    pub speed_ms: Vec<f64>,
    /// Times t of P[arrival < t], s.
    #[serde(default)]
    pub arrival_s: Vec<f64>,
    /// Percentiles of the max depth, %.
    #[serde(default = "default_percentiles")]
    pub percentiles: Vec<f64>,
    /// Raster cell of the grids, m (default: the base scene's `output.raster_cell`).
    pub raster_cell: Option<f64>,
    /// Write PNG pictures of the maps.
    #[serde(default = "yes")]
    pub png: bool,
}

fn default_percentiles() -> Vec<f64> {
    vec![10.0, 50.0, 90.0]
}

fn yes() -> bool {
    true
}

impl Default for Aggregate {
    fn default() -> Self {
        Aggregate {
            depth_m: Vec::new(),
            speed_ms: Vec::new(),
            arrival_s: Vec::new(),
            percentiles: default_percentiles(),
            raster_cell: None,
            png: true,
        }
    }
}

/// A resolved ensemble.
#[derive(Debug, Clone)]
pub struct Spec {
    /// The ensemble file.
    pub file: PathBuf,
    /// Name (the file stem if not given).
    pub name: String,
    /// The base scene file.
    pub base: PathBuf,
    /// Its text.
    pub base_text: String,
    /// The base scene, resolved.
    pub base_scene: Scene,
    /// Number of members.
    pub members: usize,
    /// The inputs.
    pub inputs: Vec<Input>,
    /// Sampling method and seed.
    pub method: Method,
    /// Seed.
    pub seed: u64,
    /// End-time override, s.
    pub until: Option<f64>,
    /// Precision override.
    pub precision: Option<Precision>,
    /// Checkpoint interval of each member, s.
    pub checkpoint_every: Option<f64>,
    /// What to aggregate.
    pub aggregate: Aggregate,
}

impl Spec {
    /// Reads and checks an ensemble file (the base scene resolved too).
    pub fn load(file: &Path) -> Result<Spec> {
        let text = crate::input_file::read_bounded(file, crate::input_file::MAX_SCENE_BYTES)?;
        let f: SpecFile =
            toml::from_str(&text).map_err(|e| InputError::file(file, e.message().to_string()))?;
        let err = |key: &str, m: String| InputError::key(file, key, m);
        if f.members == 0 || f.members > MAX_MEMBERS {
            return Err(err("members", format!("expected 1 to {MAX_MEMBERS}")));
        }
        let base = match file.parent() {
            Some(d) if f.base.is_relative() => d.join(&f.base),
            _ => f.base.clone(),
        };
        let base_text = crate::input_file::read_bounded(&base, crate::input_file::MAX_SCENE_BYTES)?;
        let base_scene = Scene::from_toml(&base, &base_text)?;
        let precision =
            match &f.precision {
                Some(p) => Some(Precision::parse(p).ok_or_else(|| {
                    err("precision", format!("`{p}`: expected f64, f32 or fast32"))
                })?),
                None => None,
            };
        for (key, v) in [("until", f.until), ("checkpoint_every", f.checkpoint_every)] {
            if v.is_some_and(|v| !(v.is_finite() && v > 0.0)) {
                return Err(err(key, "expected a finite number > 0".into()));
            }
        }
        for (k, inp) in f.input.iter().enumerate() {
            check_input(inp, f.members)
                .map_err(|m| err(&format!("input[{k}]"), format!("`{}`: {m}", inp.key)))?;
            let mut probe: toml::Table = base_text
                .parse()
                .map_err(|e: toml::de::Error| InputError::file(&base, e.message().to_string()))?;
            set_key(&mut probe, &inp.key, 1.0)
                .map_err(|m| err(&format!("input[{k}]"), format!("`{}`: {m}", inp.key)))?;
        }
        let a = &f.aggregate;
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if !finite(&a.depth_m) || !finite(&a.speed_ms) || !finite(&a.arrival_s) {
            return Err(err("aggregate", "thresholds must be finite".into()));
        }
        if a.percentiles.iter().any(|p| !(0.0..=100.0).contains(p)) {
            return Err(err("aggregate.percentiles", "expected 0 to 100".into()));
        }
        if a.raster_cell.is_some_and(|c| !(c.is_finite() && c > 0.0)) {
            return Err(err("aggregate.raster_cell", "expected > 0".into()));
        }
        let name = f.name.clone().unwrap_or_else(|| {
            file.file_stem()
                .map_or("ensemble".into(), |s| s.to_string_lossy().into_owned())
        });
        Ok(Spec {
            file: file.to_path_buf(),
            name,
            base,
            base_text,
            base_scene,
            members: f.members,
            inputs: f.input,
            method: f.sampling.method,
            seed: f.sampling.seed,
            until: f.until,
            precision,
            checkpoint_every: f.checkpoint_every,
            aggregate: f.aggregate,
        })
    }

    /// The sampled value of every input for every member: `values[member][input]`.
    pub fn sample(&self) -> Vec<Vec<f64>> {
        let n = self.members;
        let sampled: Vec<usize> = (0..self.inputs.len())
            .filter(|&k| !matches!(self.inputs[k].distribution, Distribution::List { .. }))
            .collect();
        let mut rng = SplitMix64::new(self.seed);
        let u = match self.method {
            Method::LatinHypercube => sample::latin_hypercube(n, sampled.len(), &mut rng),
            Method::MonteCarlo => sample::monte_carlo(n, sampled.len(), &mut rng),
        };
        (0..n)
            .map(|m| {
                self.inputs
                    .iter()
                    .enumerate()
                    .map(|(k, inp)| match &inp.distribution {
                        Distribution::List { values } => values[m],
                        d => {
                            let dim = sampled.iter().position(|&s| s == k).unwrap_or(0);
                            quantile(d, u[m][dim])
                        }
                    })
                    .collect()
            })
            .collect()
    }

    /// The scene of a member with `values` (one per input) set in the base scene's text.
    pub fn member_scene(&self, values: &[f64]) -> Result<Scene> {
        let mut t: toml::Table = self
            .base_text
            .parse()
            .map_err(|e: toml::de::Error| InputError::file(&self.base, e.message().to_string()))?;
        for (inp, &v) in self.inputs.iter().zip(values) {
            set_key(&mut t, &inp.key, v).map_err(|m| InputError::key(&self.file, &inp.key, m))?;
        }
        let text = toml::to_string(&t).map_err(|e| {
            InputError::file(&self.base, format!("cannot write the member scene: {e}"))
        })?;
        Scene::from_toml(&self.base, &text)
    }
}

fn check_input(inp: &Input, members: usize) -> std::result::Result<(), String> {
    let pos = |x: f64| x.is_finite() && x > 0.0;
    match &inp.distribution {
        Distribution::Uniform { min, max }
            if !(min.is_finite() && max.is_finite() && min <= max) =>
        {
            Err("uniform needs finite min <= max".into())
        }
        Distribution::Normal { mean, sd } if !(mean.is_finite() && pos(*sd)) => {
            Err("normal needs a finite mean and sd > 0".into())
        }
        Distribution::LogNormal { median, sigma } if !(pos(*median) && pos(*sigma)) => {
            Err("log-normal needs median > 0 and sigma > 0".into())
        }
        Distribution::Discrete { values, weights } => {
            if values.is_empty() || values.iter().any(|v| !v.is_finite()) {
                return Err("discrete needs finite values".into());
            }
            if let Some(w) = weights {
                let ok = w.len() == values.len()
                    && w.iter().all(|x| x.is_finite() && *x >= 0.0)
                    && w.iter().sum::<f64>() > 0.0;
                if !ok {
                    return Err("discrete weights: one per value, >= 0, not all 0".into());
                }
            }
            Ok(())
        }
        Distribution::List { values } if values.len() != members => Err(format!(
            "a list needs one value per member ({members}), found {}",
            values.len()
        )),
        Distribution::List { values } if values.iter().any(|v| !v.is_finite()) => {
            Err("list values must be finite".into())
        }
        _ => Ok(()),
    }
}

/// The value of distribution `d` at quantile `u` in (0, 1).
fn quantile(d: &Distribution, u: f64) -> f64 {
    match d {
        Distribution::Uniform { min, max } => min + u * (max - min),
        Distribution::Normal { mean, sd } => mean + sd * sample::normal_quantile(u),
        Distribution::LogNormal { median, sigma } => {
            libm::exp(libm::log(*median) + sigma * sample::normal_quantile(u))
        }
        Distribution::Discrete { values, weights } => {
            let w: Vec<f64> = weights.clone().unwrap_or_else(|| vec![1.0; values.len()]);
            let total: f64 = w.iter().sum();
            let mut acc = 0.0;
            for (v, wk) in values.iter().zip(&w) {
                acc += wk;
                if u * total < acc {
                    return *v;
                }
            }
            values[values.len() - 1]
        }
        Distribution::List { values } => values[0],
    }
}

/// Sets the numeric key at dotted `path` of `t` to `v`: an integer key gets `v` rounded,
/// a float key `v`, a missing last segment in an existing table a new float.
fn set_key(t: &mut toml::Table, path: &str, v: f64) -> std::result::Result<(), String> {
    let segs: Vec<&str> = path.split('.').collect();
    let (last, head) = segs.split_last().ok_or("empty key")?;
    let mut cur: &mut toml::Value = t
        .get_mut(head.first().copied().unwrap_or(last))
        .ok_or_else(|| format!("the base scene has no `{}`", segs[0]))?;
    if head.is_empty() {
        return set_leaf(cur, v);
    }
    for s in &head[1..] {
        cur = step(cur, s)?;
    }
    match cur {
        toml::Value::Table(tab) => match tab.get_mut(*last) {
            Some(leaf) => set_leaf(leaf, v),
            None => {
                tab.insert((*last).to_string(), toml::Value::Float(v));
                Ok(())
            }
        },
        toml::Value::Array(_) => set_leaf(step(cur, last)?, v),
        _ => Err(format!("`{path}` does not lead to a table")),
    }
}

fn step<'v>(cur: &'v mut toml::Value, s: &str) -> std::result::Result<&'v mut toml::Value, String> {
    match cur {
        toml::Value::Table(tab) => tab.get_mut(s).ok_or_else(|| format!("no key `{s}`")),
        toml::Value::Array(a) => {
            let i: usize = s
                .parse()
                .map_err(|_| format!("`{s}` is not an array index"))?;
            let n = a.len();
            a.get_mut(i)
                .ok_or_else(|| format!("index {i} past the {n} entries"))
        }
        _ => Err(format!("`{s}` is below a value, not a table")),
    }
}

fn set_leaf(leaf: &mut toml::Value, v: f64) -> std::result::Result<(), String> {
    match leaf {
        toml::Value::Integer(i) => {
            *i = libm::round(v) as i64;
            Ok(())
        }
        toml::Value::Float(f) => {
            *f = v;
            Ok(())
        }
        _ => Err("not a number in the base scene".into()),
    }
}
