//! Where in a scene's text an error is: the line of a dotted key, and toml's own errors
//! (with their line and column) as [`InputError`]s.

use crate::error::{InputError, InputLocation};
use std::path::Path;

/// Adds the line of the key to a key error about this scene file.
pub fn with_key_line(path: &Path, text: &str, mut e: InputError) -> InputError {
    if e.file != path {
        return e;
    }
    if let InputLocation::Key(k) = &e.location {
        if let Some(line) = key_line(text, k) {
            e.location = InputLocation::KeyLine(k.clone(), line);
        }
    }
    e
}

/// The 1-based line of a dotted key like `boundary[1].tag` in a TOML text, or of the
/// deepest enclosing table or array entry present when the key itself is absent.
pub fn key_line(text: &str, key: &str) -> Option<usize> {
    use toml::de::{DeTable, DeValue};
    let doc = DeTable::parse(text).ok()?;
    let mut table: &DeTable<'_> = doc.get_ref();
    let mut span: Option<std::ops::Range<usize>> = None;
    for seg in key.split('.') {
        let (name, idx) = match seg.find('[') {
            Some(b) => (
                &seg[..b],
                seg[b + 1..].trim_end_matches(']').parse::<usize>().ok(),
            ),
            None => (seg, None),
        };
        let Some((k, v)) = table.get_key_value(name) else {
            break;
        };
        span = Some(k.span());
        let mut v = v;
        if let Some(i) = idx {
            match v.get_ref() {
                DeValue::Array(a) if i < a.len() => {
                    v = &a[i];
                    span = Some(v.span());
                }
                _ => break,
            }
        }
        match v.get_ref() {
            DeValue::Table(t) => table = t,
            _ => break,
        }
    }
    let start = span?.start.min(text.len());
    Some(text[..start].matches('\n').count() + 1)
}

/// A toml parse or schema error, at its line and column when toml gives a span.
pub fn toml_error(path: &Path, text: &str, e: &toml::de::Error) -> InputError {
    let location = match e.span() {
        Some(span) => {
            let upto = &text[..span.start.min(text.len())];
            let line = upto.matches('\n').count() + 1;
            let col = upto.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            InputLocation::LineCol(line, col)
        }
        None => InputLocation::File,
    };
    InputError {
        file: path.to_path_buf(),
        location,
        message: e.message().trim().to_string(),
    }
}
