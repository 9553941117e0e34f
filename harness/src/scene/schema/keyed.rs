//! A TOML table whose keys depend on a kind, read in parts.
//!
//! serde keeps such a table as a [`KeyedTable`]: its keys and values in file order. A
//! [`TableReader`] then reads the kind ([`TableReader::kind`]), takes the keys that
//! every kind shares into one serde struct ([`TableReader::take`]: only the fields that
//! struct declares), and hands every key left to the kind's own struct
//! ([`TableReader::rest`]), which denies unknown fields. A key the kind does not use is
//! therefore rejected by serde, and the error names the key, the kind and the keys the
//! kind does use.
//!
//! Errors are [`InputError`]s at the dotted key (`boundary[1].stage`), so they get the
//! key's line like every other key error of a scene.

use crate::error::{InputError, Result};
use serde::de::value::StrDeserializer;
use serde::de::{self, DeserializeOwned, DeserializeSeed, IntoDeserializer, MapAccess, Visitor};
use serde::{Deserialize, Deserializer};
use std::fmt;
use std::path::Path;

/// A table's keys and values, in file order, not yet read.
#[derive(Debug, Default)]
pub struct KeyedTable {
    entries: Vec<(String, toml::Value)>,
}

impl<'de> Deserialize<'de> for KeyedTable {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct Entries;
        impl<'de> Visitor<'de> for Entries {
            type Value = KeyedTable;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a table")
            }
            fn visit_map<A: MapAccess<'de>>(
                self,
                mut map: A,
            ) -> std::result::Result<KeyedTable, A::Error> {
                let mut entries = Vec::new();
                while let Some(entry) = map.next_entry::<String, toml::Value>()? {
                    entries.push(entry);
                }
                Ok(KeyedTable { entries })
            }
        }
        d.deserialize_map(Entries)
    }
}

/// Reads one [`KeyedTable`] of a scene file in parts.
pub struct TableReader<'a> {
    file: &'a Path,
    /// Dotted key of the table, e.g. `boundary[1]`.
    key: String,
    table: KeyedTable,
    /// Keys of the parts read so far, in the order read.
    known: Vec<&'static str>,
    /// The kind as written, e.g. `kind = "asc"`, once read.
    kind: Option<String>,
}

impl<'a> TableReader<'a> {
    /// A reader of `table`, found at dotted key `key` of `file`.
    pub fn new(file: &'a Path, key: impl Into<String>, table: KeyedTable) -> Self {
        TableReader {
            file,
            key: key.into(),
            table,
            known: Vec::new(),
            kind: None,
        }
    }

    /// Removes key `name` and reads it as the kind of the table (a serde enum of names).
    pub fn kind<K: DeserializeOwned>(&mut self, name: &'static str) -> Result<K> {
        self.known.push(name);
        let Some(at) = self.table.entries.iter().position(|(k, _)| k == name) else {
            return Err(self.error(PartError::missing(name)));
        };
        let (_, value) = self.table.entries.remove(at);
        let toml::Value::String(s) = &value else {
            let e = PartError::at(
                name,
                format!("expected the name of a kind, found `{value}`"),
            );
            return Err(self.error(e));
        };
        self.kind = Some(format!("{name} = {value}"));
        K::deserialize(StrDeserializer::<PartError>::new(s))
            .map_err(|e| self.error(PartError::at(name, e.message)))
    }

    /// An error if the table has key `old`, a former name of key `new` (`what` says
    /// what `new` is).
    pub fn renamed(&self, old: &str, new: &str, what: &str) -> Result<()> {
        if self.table.entries.iter().any(|(k, _)| k == old) {
            let e = PartError::at(old, format!("renamed: use `{new}` ({what})"));
            return Err(self.error(e));
        }
        Ok(())
    }

    /// Reads the struct `T` from the keys it declares, removing them from the table.
    pub fn take<T: DeserializeOwned>(&mut self) -> Result<T> {
        let part = Part {
            entries: &mut self.table.entries,
            known: &mut self.known,
            all: false,
        };
        T::deserialize(part).map_err(|e| self.error(e))
    }

    /// Reads the struct `T` from every key left. `T` denies unknown fields, so a key
    /// that no part read is an error naming it and the kind (if the table has one).
    pub fn rest<T: DeserializeOwned>(mut self) -> Result<T> {
        let part = Part {
            entries: &mut self.table.entries,
            known: &mut self.known,
            all: true,
        };
        T::deserialize(part).map_err(|e| self.error(e))
    }

    fn error(&self, e: PartError) -> InputError {
        let key = match &e.key {
            Some(k) => format!("{}.{k}", self.key),
            None => self.key.clone(),
        };
        let message = if e.unknown {
            let keys: Vec<String> = self.known.iter().map(|k| format!("`{k}`")).collect();
            format!(
                "unknown field `{}`{}, expected one of {}",
                e.key.as_deref().unwrap_or_default(),
                self.kind
                    .as_ref()
                    .map_or(String::new(), |k| format!(" for {k}")),
                keys.join(", ")
            )
        } else {
            e.message
        };
        InputError::key(self.file, key, message)
    }
}

/// Why a part could not be read, and at which key of the table.
#[derive(Debug)]
struct PartError {
    /// The key, relative to the table; `None`: the table as a whole.
    key: Option<String>,
    /// The key is not one the parts read know.
    unknown: bool,
    message: String,
}

impl PartError {
    fn at(key: &str, message: impl Into<String>) -> Self {
        PartError {
            key: Some(key.to_string()),
            unknown: false,
            message: message.into(),
        }
    }

    fn missing(key: &str) -> Self {
        PartError::at(key, format!("missing field `{key}`"))
    }
}

impl fmt::Display for PartError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for PartError {}

impl de::Error for PartError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        PartError {
            key: None,
            unknown: false,
            message: msg.to_string(),
        }
    }

    fn unknown_field(field: &str, _expected: &'static [&'static str]) -> Self {
        PartError {
            key: Some(field.to_string()),
            unknown: true,
            message: String::new(),
        }
    }

    fn missing_field(field: &'static str) -> Self {
        PartError::missing(field)
    }
}

/// The deserializer of one part: a struct read from some or all of the entries left.
struct Part<'t> {
    entries: &'t mut Vec<(String, toml::Value)>,
    known: &'t mut Vec<&'static str>,
    /// Hand every entry left to the struct (else only those it declares).
    all: bool,
}

impl<'de> Deserializer<'de> for Part<'_> {
    type Error = PartError;

    fn deserialize_any<V: Visitor<'de>>(self, _: V) -> std::result::Result<V::Value, PartError> {
        Err(de::Error::custom("a table part is read as a struct"))
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> std::result::Result<V::Value, PartError> {
        self.known.extend_from_slice(fields);
        let taken: Vec<(String, toml::Value)> = if self.all {
            std::mem::take(self.entries)
        } else {
            let (mine, others) = std::mem::take(self.entries)
                .into_iter()
                .partition(|(k, _)| fields.contains(&k.as_str()));
            *self.entries = others;
            mine
        };
        visitor.visit_map(Entries {
            iter: taken.into_iter(),
            key: String::new(),
            value: None,
        })
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf
        option unit unit_struct newtype_struct seq tuple tuple_struct map enum identifier
        ignored_any
    }
}

/// The entries of a part, each value deserialized by toml with its key kept for errors.
struct Entries {
    iter: std::vec::IntoIter<(String, toml::Value)>,
    key: String,
    value: Option<toml::Value>,
}

impl<'de> MapAccess<'de> for Entries {
    type Error = PartError;

    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> std::result::Result<Option<K::Value>, PartError> {
        let Some((key, value)) = self.iter.next() else {
            return Ok(None);
        };
        self.key = key;
        self.value = Some(value);
        seed.deserialize(self.key.clone().into_deserializer())
            .map(Some)
    }

    fn next_value_seed<S: DeserializeSeed<'de>>(
        &mut self,
        seed: S,
    ) -> std::result::Result<S::Value, PartError> {
        let value = self
            .value
            .take()
            .ok_or_else(|| PartError::at(&self.key, "value read twice"))?;
        seed.deserialize(value)
            .map_err(|e| PartError::at(&self.key, e.message()))
    }
}
