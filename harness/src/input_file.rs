//! Reading an input file safely: regular files only, up to a documented size, with every
//! allocation that a file's contents decide made fallibly; and quoting a bad token in an
//! error without echoing the file.
//!
//! Every host reader (scene, Gmsh, Triangle, ESRI grid, hydrograph and particle CSVs)
//! reads through [`read_bounded`] or [`read_bounded_bytes`], so a device (`/dev/zero`), a
//! named pipe or a directory given as an input is refused before a byte is read, and a
//! file larger than its limit is refused from its size. The limits, and the counts that
//! each reader checks against them, are listed in `docs/scenes.md` (Input limits).

use crate::error::{InputError, Result};
use std::io::Read;
use std::path::Path;

/// Largest mesh, raster or CSV file read, bytes (256 MiB). A reader holds the text and
/// what it parses from it; with this bound that stays within a few GiB.
pub const MAX_INPUT_BYTES: u64 = 256 << 20;

/// Largest scene file read, bytes (16 MiB). A scene is a few kilobytes of TOML; this
/// leaves room for long inline lists of particles or polygon vertices.
pub const MAX_SCENE_BYTES: u64 = 16 << 20;

/// Characters of a token quoted in an error; a longer token is cut there and marked with
/// an ellipsis and its length.
pub const QUOTE_CHARS: usize = 40;

/// Bytes read per call while filling the buffer of a file.
const CHUNK_BYTES: usize = 64 << 10;

/// Reads a whole text file of at most `limit` bytes (see [`read_bounded_bytes`]); bytes
/// that are not UTF-8 are an error naming the line.
pub fn read_bounded(path: &Path, limit: u64) -> Result<String> {
    let bytes = read_bounded_bytes(path, limit)?;
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let line = 1 + e.as_bytes()[..at].iter().filter(|&&b| b == b'\n').count();
        InputError::line(path, line, "not valid UTF-8 text")
    })
}

/// Reads a whole regular file of at most `limit` bytes. Anything else (a device, a
/// pipe, a directory, a file that is or grows larger than `limit`) is an error before
/// or while reading, never a hang; running out of memory for the buffer is an error,
/// not an abort.
pub fn read_bounded_bytes(path: &Path, limit: u64) -> Result<Vec<u8>> {
    // Checked before opening: opening a named pipe would block until a writer appears.
    let meta = std::fs::metadata(path).map_err(|e| InputError::io(path, &e))?;
    check_kind(path, &meta, limit)?;
    let mut file = std::fs::File::open(path).map_err(|e| InputError::io(path, &e))?;
    // Checked again on the open file, in case the path changed in between.
    let meta = file.metadata().map_err(|e| InputError::io(path, &e))?;
    check_kind(path, &meta, limit)?;
    let mut buf: Vec<u8> = Vec::new();
    try_reserve(&mut buf, meta.len() as usize, path)?;
    let mut chunk = vec![0u8; CHUNK_BYTES];
    loop {
        let n = match file.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(InputError::io(path, &e)),
        };
        if (buf.len() + n) as u64 > limit {
            return Err(too_large(path, limit));
        }
        try_reserve(&mut buf, n, path)?;
        buf.extend_from_slice(&chunk[..n]);
    }
    Ok(buf)
}

fn check_kind(path: &Path, meta: &std::fs::Metadata, limit: u64) -> Result<()> {
    if !meta.is_file() {
        return Err(InputError::file(
            path,
            "not a regular file: an input must be a file (not a device, pipe or directory)",
        ));
    }
    if meta.len() > limit {
        return Err(too_large(path, limit));
    }
    Ok(())
}

fn too_large(path: &Path, limit: u64) -> InputError {
    InputError::file(
        path,
        format!("larger than the limit of {limit} bytes for this kind of input file"),
    )
}

/// `tok` for an error message: as it is when short, else its first [`QUOTE_CHARS`]
/// characters, an ellipsis and its length in bytes.
pub fn quote(tok: &str) -> String {
    match tok.char_indices().nth(QUOTE_CHARS) {
        None => tok.to_string(),
        Some((cut, _)) => format!("{}… ({} bytes)", &tok[..cut], tok.len()),
    }
}

/// Longest path an error message prints whole; a longer one keeps its first and last
/// [`PATH_KEEP_CHARS`] characters.
pub const PATH_CHARS: usize = 256;
/// Characters kept at each end of a path longer than [`PATH_CHARS`].
pub const PATH_KEEP_CHARS: usize = 100;

/// `path` for an error message: whole when at most [`PATH_CHARS`] characters (any real
/// path), else its two ends around an ellipsis, so a path built from a hostile scene
/// value still gives a readable line that ends with the file's name.
pub fn quote_path(path: &Path) -> String {
    let text = path.display().to_string();
    let n = text.chars().count();
    if n <= PATH_CHARS {
        return text;
    }
    let head: String = text.chars().take(PATH_KEEP_CHARS).collect();
    let tail: String = text.chars().skip(n - PATH_KEEP_CHARS).collect();
    format!("{head}…{tail} ({} bytes)", text.len())
}

/// Longest message an input error prints; past it the message is cut (a backstop for
/// messages whose quoted tokens hold backticks themselves).
pub const MESSAGE_CHARS: usize = 400;

/// `message` cut to [`MESSAGE_CHARS`] characters, with its length in bytes when cut.
pub fn cut_message(message: &str) -> String {
    match message.char_indices().nth(MESSAGE_CHARS) {
        None => message.to_string(),
        Some((cut, _)) => format!("{}… ({} bytes)", &message[..cut], message.len()),
    }
}

/// `message` with every backtick-quoted token cut by [`quote`]: a message that repeats a
/// key or a value as the file spells it stays readable however long that token is.
pub fn quote_tokens(message: &str) -> String {
    if !message.contains('`') || message.len() <= 2 * QUOTE_CHARS {
        return message.to_string();
    }
    let mut out = String::with_capacity(message.len().min(1024));
    for (k, part) in message.split('`').enumerate() {
        if k > 0 {
            out.push('`');
        }
        if k % 2 == 1 {
            out.push_str(&quote(part));
        } else {
            out.push_str(part);
        }
    }
    out
}

/// Reserves room for `additional` more elements, or an error naming `file` when the
/// memory cannot be had (instead of the abort of an infallible allocation).
pub fn try_reserve<T>(v: &mut Vec<T>, additional: usize, file: &Path) -> Result<()> {
    v.try_reserve(additional).map_err(|_| {
        InputError::file(
            file,
            format!(
                "out of memory: cannot hold {} more records of {} bytes",
                additional,
                std::mem::size_of::<T>()
            ),
        )
    })
}

/// Pushes `item`, growing `v` fallibly (see [`try_reserve`]).
pub fn try_push<T>(v: &mut Vec<T>, item: T, file: &Path) -> Result<()> {
    if v.len() == v.capacity() {
        try_reserve(v, 1, file)?;
    }
    v.push(item);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quote_cuts_long_tokens_on_a_character_boundary() {
        assert_eq!(quote("abc"), "abc");
        let long = "é".repeat(100);
        let q = quote(&long);
        assert!(q.starts_with(&"é".repeat(QUOTE_CHARS)), "{q}");
        assert!(q.ends_with("… (200 bytes)"), "{q}");
    }
}
