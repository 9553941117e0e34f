//! Checkpoint files of `debrisflow run --checkpoint-every T` and their reading by
//! `--resume DIR`.
//!
//! A checkpoint is one file, `checkpoint.dfc` in the run's output directory, replaced
//! atomically (a temporary file, synced, then renamed) each time one is taken, so the
//! directory always holds the last complete one. It holds the whole state of the run:
//! the kernel's (fluid, particles with their contact histories and neighbour list, the
//! clock and output schedule, the structures' impact log,
//! [`debrisflow_kernel::snapshot`]) and the harness's (release cursor, inflow/outflow
//! ledgers, maxima and arrival times, hazard fields and boulder extremes, the rows of
//! every table written at the end, the finished structure impacts, the VTK series and
//! snapshot counter, the wall time spent so far).
//!
//! # Layout (little-endian)
//! | bytes | field |
//! |---|---|
//! | 8 | magic `DFCKPT\r\n` |
//! | 4 | format version ([`FORMAT_VERSION`]) |
//! | 4 | precision: 0 f64, 1 f32, 2 fast32 |
//! | 8 | scene fingerprint ([`fingerprint`]) |
//! | 8 | end time of the run, s (`f64` bits) |
//! | 8 | checkpoint interval, s (`f64` bits) |
//! | 8 | payload length `n` |
//! | n | payload: kernel state length, kernel state, harness records |
//! | 4 | CRC-32 (IEEE) of every byte before it |
//!
//! # Reading hostile files
//! A checkpoint is read like any input ([`crate::input_file::read_bounded_bytes`]: a
//! regular file of at most [`MAX_CHECKPOINT_BYTES`]) and refused, with one error naming
//! the file, when it is truncated, fails its checksum, has another magic or version, is
//! of another scene, precision or end time, or holds a field out of range (every count
//! is checked against the bytes left before anything is allocated for it).

use crate::error::{InputError, Result};
use crate::output::csvfmt::Cell;
use crate::scene::{Precision, Scene};
use debrisflow_kernel::snapshot::{Load, Save, Snapshot};
use std::path::{Path, PathBuf};

/// Name of the checkpoint file in a run's output directory.
pub const CHECKPOINT_FILE: &str = "checkpoint.dfc";

/// Version of the layout; a file of another version is refused.
pub const FORMAT_VERSION: u32 = 2;

/// Largest checkpoint read, bytes (4 GiB).
pub const MAX_CHECKPOINT_BYTES: u64 = 4 << 30;

const MAGIC: &[u8; 8] = b"DFCKPT\r\n";
const HEADER_BYTES: usize = 8 + 4 + 4 + 8 + 8 + 8 + 8;

/// The header of a checkpoint.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Header {
    /// Precision of the run.
    pub precision: Precision,
    /// Fingerprint of the scene ([`fingerprint`]).
    pub fingerprint: u64,
    /// End time of the run, s.
    pub end_time: f64,
    /// Checkpoint interval, s.
    pub every: f64,
}

/// Path of the checkpoint of output directory `dir`.
pub fn path_in(dir: &Path) -> PathBuf {
    dir.join(CHECKPOINT_FILE)
}

/// Removes the checkpoint of output directory `dir`, if any (a completed run's is of no
/// more use).
pub fn remove(dir: &Path) -> Result<()> {
    let p = path_in(dir);
    match std::fs::remove_file(&p) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(InputError::io(&p, &e)),
    }
}

/// Removes the temporary files (`.NAME.XXXXXX.partial`, [`crate::output::Staged`]) that a
/// process killed while writing left in output directory `dir`: a resumed run writes
/// those files again.
pub fn remove_stale_temporaries(dir: &Path) -> Result<()> {
    let entries = std::fs::read_dir(dir).map_err(|e| InputError::io(dir, &e))?;
    for e in entries.flatten() {
        let name = e.file_name();
        let name = name.to_string_lossy();
        let stale = name.starts_with('.') && name.ends_with(".partial");
        if stale && e.file_type().is_ok_and(|t| t.is_file()) {
            std::fs::remove_file(e.path()).map_err(|err| InputError::io(&e.path(), &err))?;
        }
    }
    Ok(())
}

fn precision_code(p: Precision) -> u32 {
    match p {
        Precision::F64 => 0,
        Precision::F32 => 1,
        Precision::Fast32 => 2,
    }
}

/// FNV-1a over the text a `fmt::Write` receives.
struct TextDigest(debrisflow_kernel::digest::Digest);

impl std::fmt::Write for TextDigest {
    fn write_str(&mut self, s: &str) -> std::fmt::Result {
        self.0.bytes(s.as_bytes());
        Ok(())
    }
}

/// The fingerprint of a resolved scene: FNV-1a over its full `Debug` text (every number
/// in its shortest round-trip form, the mesh, the initial state, boundaries, particles,
/// parameters), with the scene file's path left out, and the kernel version. Two scenes
/// that differ in any input the run reads differ here.
pub fn fingerprint(scene: &Scene) -> u64 {
    use std::fmt::Write;
    let mut s = scene.clone();
    s.file = PathBuf::new();
    let mut d = TextDigest(debrisflow_kernel::digest::Digest::new());
    let _ = write!(d, "{}\n{s:?}", debrisflow_kernel::VERSION);
    d.0.value()
}

/// Appends the harness's part of a checkpoint payload.
#[derive(Default)]
pub struct Writer {
    /// The bytes so far.
    pub bytes: Vec<u8>,
}

impl Writer {
    /// A `u64`.
    pub fn u64(&mut self, v: u64) {
        self.bytes.extend_from_slice(&v.to_le_bytes());
    }
    /// An `f64`, exactly.
    pub fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    /// A slice of `f64`, with its length.
    pub fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        for &x in v {
            self.f64(x);
        }
    }
    /// A string, with its length.
    pub fn str(&mut self, s: &str) {
        self.u64(s.len() as u64);
        self.bytes.extend_from_slice(s.as_bytes());
    }
    /// A table row: its width, then each cell as a tag and its value.
    pub fn row(&mut self, row: &[Cell]) {
        self.u64(row.len() as u64);
        for c in row {
            match c {
                Cell::F64(v) => {
                    self.bytes.push(0);
                    self.f64(*v);
                }
                Cell::F32(v) => {
                    self.bytes.push(1);
                    self.u64(u64::from(v.to_bits()));
                }
                Cell::Int(v) => {
                    self.bytes.push(2);
                    self.u64(*v as u64);
                }
                Cell::Text(s) => {
                    self.bytes.push(3);
                    self.str(s);
                }
            }
        }
    }
    /// Rows of a table, with their count.
    pub fn rows(&mut self, rows: &[Vec<Cell>]) {
        self.u64(rows.len() as u64);
        for r in rows {
            self.row(r);
        }
    }
}

/// Reads the harness's part of a checkpoint payload; every error names the file.
pub struct Reader<'b> {
    file: &'b Path,
    bytes: &'b [u8],
    at: usize,
}

impl<'b> Reader<'b> {
    /// A reader of `bytes`, from checkpoint `file`.
    pub fn new(file: &'b Path, bytes: &'b [u8]) -> Self {
        Reader { file, bytes, at: 0 }
    }
    /// The error for a bad field `what`.
    pub fn bad(&self, what: &str) -> InputError {
        InputError::file(
            self.file,
            format!(
                "corrupt checkpoint: {what} at payload byte {} (delete it to start the run afresh)",
                self.at
            ),
        )
    }
    fn take(&mut self, what: &str, n: usize) -> Result<&'b [u8]> {
        match self.at.checked_add(n) {
            Some(end) if end <= self.bytes.len() => {
                let b = &self.bytes[self.at..end];
                self.at = end;
                Ok(b)
            }
            _ => Err(self.bad(&format!("{what} cut short"))),
        }
    }
    /// A `u64`.
    pub fn u64(&mut self, what: &str) -> Result<u64> {
        let b = self.take(what, 8)?;
        let mut w = [0u8; 8];
        w.copy_from_slice(b);
        Ok(u64::from_le_bytes(w))
    }
    /// An `f64`.
    pub fn f64(&mut self, what: &str) -> Result<f64> {
        self.u64(what).map(f64::from_bits)
    }
    /// A count of items of at least `min_bytes` each, at most `max` (checked against the
    /// bytes left before anything is allocated).
    pub fn count(&mut self, what: &str, min_bytes: usize, max: usize) -> Result<usize> {
        let n = self.u64(what)?;
        let left = (self.bytes.len() - self.at) / min_bytes.max(1);
        if n > max as u64 || n > left as u64 {
            return Err(self.bad(&format!("{what} count {n} out of range")));
        }
        Ok(n as usize)
    }
    /// A slice of exactly `n` `f64`s.
    pub fn f64s(&mut self, what: &str, n: usize) -> Result<Vec<f64>> {
        let got = self.count(what, 8, n)?;
        if got != n {
            return Err(self.bad(&format!("{what}: {got} values, expected {n}")));
        }
        (0..n).map(|_| self.f64(what)).collect()
    }
    /// A string of at most `max` bytes.
    pub fn str(&mut self, what: &str, max: usize) -> Result<String> {
        let n = self.count(what, 1, max)?;
        let b = self.take(what, n)?;
        String::from_utf8(b.to_vec()).map_err(|_| self.bad(&format!("{what} not UTF-8")))
    }
    /// A table row of exactly `width` cells.
    pub fn row(&mut self, what: &str, width: usize) -> Result<Vec<Cell>> {
        let n = self.count(what, 9, width)?;
        if n != width {
            return Err(self.bad(&format!("{what}: a row of {n} cells, expected {width}")));
        }
        let mut row = Vec::with_capacity(n);
        for _ in 0..n {
            let tag = self.take(what, 1)?[0];
            row.push(match tag {
                0 => Cell::F64(self.f64(what)?),
                1 => Cell::F32(f32::from_bits(self.u64(what)? as u32)),
                2 => Cell::Int(self.u64(what)? as i64),
                3 => Cell::Text(self.str(what, 1 << 20)?),
                _ => return Err(self.bad(&format!("{what}: unknown cell kind {tag}"))),
            });
        }
        Ok(row)
    }
    /// Rows of a table of `width` columns.
    pub fn rows(&mut self, what: &str, width: usize) -> Result<Vec<Vec<Cell>>> {
        let n = self.count(what, 8 + 9 * width, usize::MAX)?;
        (0..n).map(|_| self.row(what, width)).collect()
    }
    /// Fails unless every byte was read.
    pub fn finish(&self) -> Result<()> {
        if self.at != self.bytes.len() {
            return Err(self.bad("bytes after the last field"));
        }
        Ok(())
    }
}

/// Frames a checkpoint: header, the kernel state `state` (saved now), the harness
/// records, checksum.
pub fn encode<S: Snapshot>(header: &Header, state: &mut S, harness: &[u8]) -> Vec<u8> {
    let mut kernel = Vec::new();
    // Saving reads the state and cannot fail.
    let _ = state.snapshot(&mut Save::new(|b: &[u8]| kernel.extend_from_slice(b)));
    let mut out = Vec::with_capacity(HEADER_BYTES + 8 + kernel.len() + harness.len() + 4);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&precision_code(header.precision).to_le_bytes());
    out.extend_from_slice(&header.fingerprint.to_le_bytes());
    out.extend_from_slice(&header.end_time.to_bits().to_le_bytes());
    out.extend_from_slice(&header.every.to_bits().to_le_bytes());
    let payload = 8 + kernel.len() + harness.len();
    out.extend_from_slice(&(payload as u64).to_le_bytes());
    out.extend_from_slice(&(kernel.len() as u64).to_le_bytes());
    out.extend_from_slice(&kernel);
    out.extend_from_slice(harness);
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    out
}

/// A checkpoint read and checked (magic, version, length, checksum), not yet restored.
pub struct Checkpoint {
    /// The file.
    pub file: PathBuf,
    /// Its header.
    pub header: Header,
    bytes: Vec<u8>,
    kernel: std::ops::Range<usize>,
    harness: std::ops::Range<usize>,
}

impl Checkpoint {
    /// Reads the checkpoint of output directory `dir` (see the module doc).
    pub fn read(dir: &Path) -> Result<Checkpoint> {
        let file = path_in(dir);
        if !file.exists() {
            return Err(InputError::file(
                &file,
                "no checkpoint to resume from (was the run started with --checkpoint-every, and has it taken one?)",
            ));
        }
        let bytes = crate::input_file::read_bounded_bytes(&file, MAX_CHECKPOINT_BYTES)?;
        let ck = Checkpoint::parse(file, bytes)?;
        remove_stale_temporaries(dir)?;
        Ok(ck)
    }

    /// Checks the framing of checkpoint `bytes` read from `file`.
    pub fn parse(file: PathBuf, bytes: Vec<u8>) -> Result<Checkpoint> {
        let bad = |m: &str| InputError::file(&file, format!("not a usable checkpoint: {m}"));
        if bytes.len() < HEADER_BYTES + 8 + 4 || &bytes[..8] != MAGIC {
            return Err(bad(if bytes.len() >= 8 && &bytes[..8] == MAGIC {
                "truncated (shorter than its header)"
            } else {
                "not a debrisflow checkpoint (wrong magic bytes)"
            }));
        }
        let u32_at =
            |o: usize| u32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
        let u64_at = |o: usize| {
            let mut w = [0u8; 8];
            w.copy_from_slice(&bytes[o..o + 8]);
            u64::from_le_bytes(w)
        };
        let version = u32_at(8);
        if version != FORMAT_VERSION {
            return Err(bad(&format!(
                "format version {version}, this debrisflow reads version {FORMAT_VERSION}"
            )));
        }
        let payload = u64_at(40);
        let expect = (HEADER_BYTES as u64)
            .checked_add(payload)
            .and_then(|n| n.checked_add(4));
        if expect != Some(bytes.len() as u64) {
            return Err(bad(&format!(
                "truncated or padded: {} bytes, its header says {}",
                bytes.len(),
                expect.map_or_else(|| "more than exist".into(), |n| n.to_string())
            )));
        }
        let body = bytes.len() - 4;
        if crc32fast::hash(&bytes[..body]) != u32_at(body) {
            return Err(bad("checksum mismatch (the file is corrupt)"));
        }
        let precision = match u32_at(12) {
            0 => Precision::F64,
            1 => Precision::F32,
            2 => Precision::Fast32,
            c => return Err(bad(&format!("unknown precision code {c}"))),
        };
        let header = Header {
            precision,
            fingerprint: u64_at(16),
            end_time: f64::from_bits(u64_at(24)),
            every: f64::from_bits(u64_at(32)),
        };
        let kl = u64_at(HEADER_BYTES);
        let k0 = HEADER_BYTES + 8;
        if kl > (body - k0) as u64 {
            return Err(bad("kernel state longer than the payload"));
        }
        let k1 = k0 + kl as usize;
        Ok(Checkpoint {
            file,
            header,
            bytes,
            kernel: k0..k1,
            harness: k1..body,
        })
    }

    /// Fails unless the checkpoint is of `scene` in `precision` up to `end_time`.
    pub fn check_run(&self, scene: &Scene, precision: Precision, end_time: f64) -> Result<()> {
        let h = &self.header;
        let mut why = Vec::new();
        if h.fingerprint != fingerprint(scene) {
            why.push(format!(
                "it is of another scene (or another version of the scene `{}`)",
                scene.name
            ));
        }
        if h.precision != precision {
            why.push(format!(
                "it was taken in precision {}, not {}",
                h.precision.name(),
                precision.name()
            ));
        }
        if h.end_time.to_bits() != end_time.to_bits() {
            why.push(format!(
                "it is of a run to t = {} s, not {end_time} s (give the same --until)",
                h.end_time
            ));
        }
        if why.is_empty() {
            Ok(())
        } else {
            Err(InputError::file(
                &self.file,
                format!("cannot resume from this checkpoint: {}", why.join("; ")),
            ))
        }
    }

    /// Restores the kernel state into `state` (freshly built for the same scene).
    pub fn restore_kernel<S: Snapshot>(&self, state: &mut S) -> Result<()> {
        let mut load = Load::new(&self.bytes[self.kernel.clone()]);
        state
            .snapshot(&mut load)
            .and_then(|()| load.finish())
            .map_err(|e| InputError::file(&self.file, format!("corrupt checkpoint: {e}")))
    }

    /// The harness records, to read.
    pub fn harness(&self) -> Reader<'_> {
        Reader::new(&self.file, &self.bytes[self.harness.clone()])
    }
}
