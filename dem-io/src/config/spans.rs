//! Where each key of a study file is: the dotted path of every key with the byte spans
//! of key and value, so that every error names its line and column; unknown keys are
//! rejected here, with the closest known key suggested.

use super::Config;
use super::error::{ConfigError, Location, collect};
use std::ops::Range;
use toml::de::{DeTable, DeValue};

/// The name of the last `[section]` header that starts before byte `offset` of `text`
/// (`None` before the first one), for a message that must name a dotted key.
fn section_before(text: &str, offset: usize) -> Option<String> {
    let before = text.get(..offset)?;
    // the header line holding `offset` itself (a section given twice) does not count
    let complete = &before[..before.rfind('\n').map_or(0, |k| k + 1)];
    complete.lines().rev().find_map(|line| {
        let line = line.trim();
        let inner = line.strip_prefix('[')?.split(']').next()?;
        Some(inner.trim_matches(['[', ']']).trim().to_string())
    })
}

/// Dotted paths of the keys of a file with the spans of key and value.
pub(super) struct SpanIndex {
    origin: String,
    line_starts: Vec<usize>,
    text_len: usize,
    text: String,
    entries: Vec<(String, Range<usize>, Range<usize>)>,
}

impl SpanIndex {
    /// An index of no file (a configuration built in code).
    pub(super) fn empty() -> Self {
        Self {
            origin: String::new(),
            line_starts: vec![0],
            text_len: 0,
            text: String::new(),
            entries: Vec::new(),
        }
    }

    /// Parses `text` for spans and rejects unknown keys.
    pub(super) fn build(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let mut line_starts = vec![0];
        line_starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        let mut index = Self {
            origin: origin.to_string(),
            line_starts,
            text_len: text.len(),
            text: text.to_string(),
            entries: Vec::new(),
        };
        let table = DeTable::parse(text).map_err(|e| {
            let mut message = e.message().trim().to_string();
            if let Some(span) = e.span()
                && message.contains("duplicate key")
                && !message.contains('`')
            {
                // the parser's message names no key: the span is the key itself
                let key = text.get(span.clone()).unwrap_or("").trim();
                let dotted = match section_before(text, span.start) {
                    Some(section) if !key.starts_with('[') && section != key => {
                        format!("{section}.{key}")
                    }
                    _ => key.trim_matches(['[', ']']).to_string(),
                };
                if !dotted.is_empty() {
                    message = format!("{message} `{dotted}`");
                }
            }
            ConfigError::Syntax {
                location: index.location(e.span().map(|s| s.start).unwrap_or(0)),
                message,
            }
        })?;
        let schema = schema();
        let mut errors = Vec::new();
        index.walk(table.get_ref(), Some(&schema), "", &mut errors);
        collect(errors)?;
        Ok(index)
    }

    fn walk(
        &mut self,
        table: &DeTable<'_>,
        schema: Option<&toml::Table>,
        prefix: &str,
        errors: &mut Vec<ConfigError>,
    ) {
        for (key, value) in table.iter() {
            let name: &str = key.get_ref();
            let path = if prefix.is_empty() {
                name.to_string()
            } else {
                format!("{prefix}.{name}")
            };
            let known = schema.and_then(|s| s.get(name));
            if OPTIONAL_TABLES.contains(&path.as_str()) {
                // absent from the default's schema; its keys are checked by its type
                self.entries.push((path.clone(), key.span(), value.span()));
                self.walk_value(value.get_ref(), None, &path, errors);
                continue;
            }
            if let Some(schema) = schema
                && known.is_none()
            {
                errors.push(ConfigError::UnknownKey {
                    key: path.clone(),
                    location: Some(self.location(key.span().start)),
                    suggestion: suggest(name, prefix, schema),
                });
                continue;
            }
            self.entries.push((path.clone(), key.span(), value.span()));
            self.walk_value(value.get_ref(), known, &path, errors);
        }
    }

    fn walk_value(
        &mut self,
        value: &DeValue<'_>,
        schema: Option<&toml::Value>,
        path: &str,
        errors: &mut Vec<ConfigError>,
    ) {
        match value {
            DeValue::Table(t) => {
                // keys are checked where the schema knows the table's keys; elsewhere
                // (an optional table) only noted, so that messages can name them
                let s = schema.and_then(|s| s.as_table());
                if s.is_some() || schema.is_none() {
                    self.walk(t, s, path, errors);
                }
            }
            DeValue::Array(items) => {
                let element = schema.and_then(|s| s.as_array()).and_then(|a| a.first());
                for (k, item) in items.iter().enumerate() {
                    let p = format!("{path}[{k}]");
                    self.entries.push((p.clone(), item.span(), item.span()));
                    self.walk_value(item.get_ref(), element, &p, errors);
                }
            }
            _ => {}
        }
    }

    fn location(&self, offset: usize) -> Location {
        let offset = offset.min(self.text_len);
        let line = match self.line_starts.binary_search(&offset) {
            Ok(i) => i,
            Err(i) => i.saturating_sub(1),
        };
        let start = self.line_starts.get(line).copied().unwrap_or(0);
        let column = self
            .text
            .get(start..offset)
            .map(|s| s.chars().count())
            .unwrap_or(0)
            + 1;
        Location {
            file: self.origin.clone(),
            line: line + 1,
            column,
        }
    }

    /// Location of the key `path` in the file, if it was written there.
    pub(super) fn locate(&self, path: &str) -> Option<Location> {
        self.entries
            .iter()
            .find(|(p, _, _)| p == path)
            .map(|(_, k, _)| self.location(k.start))
    }

    /// The innermost key whose value holds byte `offset`.
    fn key_at(&self, offset: usize) -> Option<&(String, Range<usize>, Range<usize>)> {
        self.entries
            .iter()
            .filter(|(_, k, v)| v.contains(&offset) || k.contains(&offset))
            .min_by_key(|(_, _, v)| v.len())
    }

    /// Maps a deserialization error to the key it is about.
    pub(super) fn serde_error(&self, e: &toml::de::Error) -> ConfigError {
        let message = e.message().trim().to_string();
        let span = e.span();
        let entry = span.as_ref().and_then(|s| self.key_at(s.start));
        let (key, location) = match (entry, span.clone()) {
            (Some((p, k, _)), _) => (p.clone(), Some(self.location(k.start))),
            (None, Some(s)) => (String::new(), Some(self.location(s.start))),
            (None, None) => (String::new(), None),
        };
        // the parser writes a float it cannot take as its full decimal expansion (1e300:
        // three hundred digits); the file's own text for it is shorter and recognisable
        let message = match (message.find("floating point `"), span.as_ref()) {
            (Some(at), Some(s)) => {
                let start = at + "floating point `".len();
                match (message[start..].find('`'), self.text.get(s.clone())) {
                    (Some(len), Some(written)) if len > 24 => format!(
                        "{}{}{}",
                        &message[..start],
                        written.trim(),
                        &message[start + len..]
                    ),
                    _ => message,
                }
            }
            _ => message,
        };
        let message = match variant_suggestion(&message) {
            Some(s) => format!("{message}; did you mean `{s}`?"),
            None => message,
        };
        ConfigError::Type {
            key,
            location,
            message,
        }
    }
}

/// The default configuration as a TOML table: the schema of known keys.
/// Tables and keys that the default study leaves out (`None`), whose values their own types check
/// (unknown fields refused by name), with the key where they sit.
pub(super) const OPTIONAL_TABLES: [&str; 4] = [
    "material.contact",
    "engine.ranks",
    "engine.summation",
    "walls.extent",
];

pub(super) fn schema() -> toml::Table {
    match toml::Value::try_from(Config::default()) {
        Ok(toml::Value::Table(t)) => t,
        _ => toml::Table::new(),
    }
}

/// The closest known key to `name`: in the same table by edit distance, or the same
/// name in another section.
fn suggest(name: &str, prefix: &str, table: &toml::Table) -> Option<String> {
    let join = |k: &str| {
        if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        }
    };
    let best = table
        .keys()
        .map(|k| (strsim::levenshtein(name, k), k))
        .min();
    if let Some((d, k)) = best
        && d <= (name.chars().count() / 2).max(2)
    {
        return Some(join(k));
    }
    // The key may belong to another section.
    let root = schema();
    for (section, value) in &root {
        if let Some(t) = value.as_table()
            && t.contains_key(name)
        {
            return Some(format!("{section}.{name}"));
        }
    }
    None
}

/// For "unknown variant `x`, expected one of `a`, `b`": the closest of a, b.
fn variant_suggestion(message: &str) -> Option<String> {
    if !message.contains("unknown variant") {
        return None;
    }
    let quoted: Vec<&str> = message.split('`').skip(1).step_by(2).collect();
    let (given, options) = quoted.split_first()?;
    options
        .iter()
        .map(|o| (strsim::levenshtein(given, o), *o))
        .min()
        .filter(|(d, o)| *d <= (o.len() / 2).max(2))
        .map(|(_, o)| o.to_string())
}
