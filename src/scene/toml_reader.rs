//! A small reader over toml's spanned document: typed getters that record which keys were
//! used, so that every unknown key, wrong type or out-of-range value is reported with the
//! file, the line and the key, and the closest known key when one is near.
//!
//! This is the only file that knows TOML.

use std::borrow::Cow;
use std::path::Path;

use toml::Spanned;
use toml::de::{DeArray, DeTable, DeValue};

use super::SceneError;

/// Maps byte offsets of a source text to 1-based line numbers.
pub struct Source<'a> {
    pub file: &'a Path,
    line_starts: Vec<usize>,
}

impl<'a> Source<'a> {
    pub fn new(file: &'a Path, text: &str) -> Self {
        let mut line_starts = vec![0];
        line_starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        Source { file, line_starts }
    }

    pub fn line(&self, offset: usize) -> usize {
        self.line_starts.partition_point(|&s| s <= offset)
    }

    pub fn error(&self, offset: usize, message: impl Into<String>) -> SceneError {
        SceneError::At {
            file: self.file.display().to_string(),
            line: self.line(offset),
            message: message.into(),
        }
    }
}

/// Parses a whole document.
pub fn parse<'i>(src: &Source, text: &'i str) -> Result<Spanned<DeTable<'i>>, SceneError> {
    DeTable::parse(text).map_err(|e| {
        let offset = e.span().map(|s| s.start).unwrap_or(0);
        let msg = e.message().trim().to_string();
        src.error(offset, format!("not valid TOML: {msg}"))
    })
}

/// One TOML table being read: `context` names it in messages ("[[light]] #2").
pub struct Table<'t, 'i> {
    src: &'t Source<'t>,
    table: &'t DeTable<'i>,
    offset: usize,
    context: String,
    used: Vec<&'static str>,
}

/// A value with the offset of its key, for messages about it after reading.
#[derive(Clone, Copy, Debug)]
pub struct At<T> {
    pub value: T,
    pub offset: usize,
}

fn type_name(v: &DeValue) -> &'static str {
    match v {
        DeValue::String(_) => "a string",
        DeValue::Integer(_) => "an integer",
        DeValue::Float(_) => "a float",
        DeValue::Boolean(_) => "a boolean",
        DeValue::Datetime(_) => "a date",
        DeValue::Array(_) => "an array",
        DeValue::Table(_) => "a table",
    }
}

/// Levenshtein distance, for "did you mean".
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1];
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != *cb);
            cur.push(sub.min(prev[j + 1] + 1).min(cur[j] + 1));
        }
        prev = cur;
    }
    prev[b.len()]
}

/// The known key closest to `key`, if it is close enough to be a typo.
pub fn closest<'k>(key: &str, known: &[&'k str]) -> Option<&'k str> {
    known
        .iter()
        .map(|k| (edit_distance(key, k), *k))
        .filter(|(d, k)| *d <= 2.max(k.len() / 3))
        .min()
        .map(|(_, k)| k)
}

impl<'t, 'i> Table<'t, 'i> {
    pub fn new(
        src: &'t Source<'t>,
        table: &'t DeTable<'i>,
        offset: usize,
        context: impl Into<String>,
    ) -> Self {
        Table {
            src,
            table,
            offset,
            context: context.into(),
            used: Vec::new(),
        }
    }

    pub fn set_context(&mut self, context: String) {
        self.context = context;
    }

    pub fn context(&self) -> &str {
        &self.context
    }

    pub fn offset(&self) -> usize {
        self.offset
    }

    pub fn src(&self) -> &'t Source<'t> {
        self.src
    }

    /// An error at this table's header.
    pub fn error_here(&self, message: impl Into<String>) -> SceneError {
        self.src.error(self.offset, message)
    }

    /// A required key is absent: if a key present in the table looks like a typo of it,
    /// that is the error to report (at the typo's line); otherwise `message` at the header.
    pub fn missing(&self, key: &str, message: impl Into<String>) -> SceneError {
        for (k, _) in self.table.iter() {
            let name = k.get_ref().as_ref();
            if name != key && closest(name, &[key]).is_some() {
                return self.src.error(
                    k.span().start,
                    format!(
                        "unknown key `{name}` in {}; did you mean `{key}`?",
                        self.context
                    ),
                );
            }
        }
        self.error_here(message)
    }

    fn entry(
        &mut self,
        key: &'static str,
    ) -> Option<(&'t Spanned<Cow<'i, str>>, &'t Spanned<DeValue<'i>>)> {
        self.used.push(key);
        self.table.get_key_value(key)
    }

    pub fn has(&self, key: &str) -> bool {
        self.table.contains_key(key)
    }

    /// An error about `key` (at its offset), in this table's context.
    pub fn key_error(&self, key_offset: usize, key: &str, what: String) -> SceneError {
        self.src.error(
            key_offset,
            format!("key `{key}` in {}: {what}", self.context),
        )
    }

    /// Marks keys as known without reading them (for messages about keys of another variant).
    pub fn allow(&mut self, keys: &[&'static str]) {
        self.used.extend_from_slice(keys);
    }

    /// Every key not read is an error naming it, its line and the closest known key.
    pub fn finish(self, all_known: &[&'static str]) -> Result<(), SceneError> {
        for (key, _) in self.table.iter() {
            let name = key.get_ref().as_ref();
            if self.used.contains(&name) {
                continue;
            }
            let offset = key.span().start;
            let mut msg = format!("unknown key `{name}` in {}", self.context);
            if all_known.contains(&name) {
                msg = format!("key `{name}` does not apply to {}", self.context);
            } else if let Some(c) = closest(name, all_known) {
                msg.push_str(&format!("; did you mean `{c}`?"));
            } else {
                msg.push_str(&format!("; known keys: {}", all_known.join(", ")));
            }
            return Err(self.src.error(offset, msg));
        }
        Ok(())
    }

    fn number_of(&self, key: &str, koff: usize, v: &DeValue) -> Result<f64, SceneError> {
        let parsed = match v {
            DeValue::Integer(i) => i64::from_str_radix(i.as_str(), i.radix())
                .ok()
                .map(|x| x as f64),
            DeValue::Float(f) => f.as_str().replace('_', "").parse::<f64>().ok(),
            other => {
                return Err(self.key_error(
                    koff,
                    key,
                    format!("expected a number, found {}", type_name(other)),
                ));
            }
        };
        match parsed {
            Some(x) if x.is_finite() => Ok(x),
            _ => Err(self.key_error(koff, key, "expected a finite number".into())),
        }
    }

    /// A finite number (integer or float).
    pub fn number(&mut self, key: &'static str) -> Result<Option<At<f64>>, SceneError> {
        let Some((k, v)) = self.entry(key) else {
            return Ok(None);
        };
        let koff = k.span().start;
        Ok(Some(At {
            value: self.number_of(key, koff, v.get_ref())?,
            offset: koff,
        }))
    }

    /// A finite number within [lo, hi]; `what` describes the range for the message.
    pub fn number_in(
        &mut self,
        key: &'static str,
        default: f64,
        ok: impl Fn(f64) -> bool,
        what: &str,
    ) -> Result<f64, SceneError> {
        match self.number(key)? {
            None => Ok(default),
            Some(At { value, offset }) if ok(value) => {
                let _ = offset;
                Ok(value)
            }
            Some(At { value, offset }) => Err(self.key_error(
                offset,
                key,
                format!("{value} is out of range: expected {what}"),
            )),
        }
    }

    /// A non-negative integer within [lo, hi].
    pub fn integer_in(
        &mut self,
        key: &'static str,
        default: u64,
        lo: u64,
        hi: u64,
    ) -> Result<u64, SceneError> {
        let Some((k, v)) = self.entry(key) else {
            return Ok(default);
        };
        let koff = k.span().start;
        match v.get_ref() {
            DeValue::Integer(i) => match i64::from_str_radix(i.as_str(), i.radix()) {
                Ok(x) if x >= lo as i64 && (x as u64) <= hi => Ok(x as u64),
                _ => Err(self.key_error(
                    koff,
                    key,
                    format!(
                        "{} is out of range: expected an integer in {lo}..={hi}",
                        i.as_str()
                    ),
                )),
            },
            other => Err(self.key_error(
                koff,
                key,
                format!("expected an integer, found {}", type_name(other)),
            )),
        }
    }

    pub fn boolean(&mut self, key: &'static str, default: bool) -> Result<bool, SceneError> {
        let Some((k, v)) = self.entry(key) else {
            return Ok(default);
        };
        match v.get_ref() {
            DeValue::Boolean(b) => Ok(*b),
            other => Err(self.key_error(
                k.span().start,
                key,
                format!("expected true or false, found {}", type_name(other)),
            )),
        }
    }

    /// A string, with its key offset.
    pub fn string(&mut self, key: &'static str) -> Result<Option<At<String>>, SceneError> {
        let Some((k, v)) = self.entry(key) else {
            return Ok(None);
        };
        match v.get_ref() {
            DeValue::String(s) => Ok(Some(At {
                value: s.to_string(),
                offset: k.span().start,
            })),
            other => Err(self.key_error(
                k.span().start,
                key,
                format!("expected a string, found {}", type_name(other)),
            )),
        }
    }

    /// One of a fixed set of words.
    pub fn choice<T: Copy>(
        &mut self,
        key: &'static str,
        default: T,
        options: &[(&'static str, T)],
    ) -> Result<T, SceneError> {
        let Some(At { value, offset }) = self.string(key)? else {
            return Ok(default);
        };
        if let Some((_, t)) = options.iter().find(|(n, _)| *n == value) {
            return Ok(*t);
        }
        let names: Vec<&str> = options.iter().map(|(n, _)| *n).collect();
        let mut msg = format!(
            "`{value}` is not one of {}",
            names
                .iter()
                .map(|n| format!("\"{n}\""))
                .collect::<Vec<_>>()
                .join(", ")
        );
        if let Some(c) = closest(&value, &names) {
            msg.push_str(&format!("; did you mean \"{c}\"?"));
        }
        Err(self.key_error(offset, key, msg))
    }

    fn numbers_of(
        &self,
        key: &str,
        koff: usize,
        a: &DeArray,
        n: usize,
    ) -> Result<Vec<f64>, SceneError> {
        if a.len() != n {
            return Err(self.key_error(
                koff,
                key,
                format!("expected {n} numbers, found an array of {}", a.len()),
            ));
        }
        a.iter()
            .map(|v| self.number_of(key, koff, v.get_ref()))
            .collect()
    }

    /// A fixed-length array of finite numbers.
    pub fn numbers(
        &mut self,
        key: &'static str,
        n: usize,
    ) -> Result<Option<At<Vec<f64>>>, SceneError> {
        let Some((k, v)) = self.entry(key) else {
            return Ok(None);
        };
        let koff = k.span().start;
        match v.get_ref() {
            DeValue::Array(a) => Ok(Some(At {
                value: self.numbers_of(key, koff, a, n)?,
                offset: koff,
            })),
            other => Err(self.key_error(
                koff,
                key,
                format!(
                    "expected an array of {n} numbers, found {}",
                    type_name(other)
                ),
            )),
        }
    }

    /// `[x, y, z]`, or one number meaning all three when `splat` is allowed.
    pub fn vec3(
        &mut self,
        key: &'static str,
        splat: bool,
    ) -> Result<Option<At<[f64; 3]>>, SceneError> {
        let Some((k, v)) = self.entry(key) else {
            return Ok(None);
        };
        let koff = k.span().start;
        let value = match v.get_ref() {
            DeValue::Array(a) => {
                let xs = self.numbers_of(key, koff, a, 3)?;
                [xs[0], xs[1], xs[2]]
            }
            DeValue::Integer(_) | DeValue::Float(_) if splat => {
                let x = self.number_of(key, koff, v.get_ref())?;
                [x, x, x]
            }
            other => {
                let want = if splat {
                    "a number or an array of 3 numbers"
                } else {
                    "an array of 3 numbers"
                };
                return Err(self.key_error(
                    koff,
                    key,
                    format!("expected {want}, found {}", type_name(other)),
                ));
            }
        };
        Ok(Some(At {
            value,
            offset: koff,
        }))
    }

    /// A sub-table (inline or not), with a context name for its messages.
    pub fn table(
        &mut self,
        key: &'static str,
        context: String,
    ) -> Result<Option<Table<'t, 'i>>, SceneError> {
        let Some((k, v)) = self.entry(key) else {
            return Ok(None);
        };
        match v.get_ref() {
            DeValue::Table(t) => Ok(Some(Table::new(self.src, t, k.span().start, context))),
            other => Err(self.key_error(
                k.span().start,
                key,
                format!("expected a table, found {}", type_name(other)),
            )),
        }
    }

    /// An array of tables (`[[light]]`).
    pub fn array_of_tables(&mut self, key: &'static str) -> Result<Vec<Table<'t, 'i>>, SceneError> {
        let Some((k, v)) = self.entry(key) else {
            return Ok(Vec::new());
        };
        let DeValue::Array(a) = v.get_ref() else {
            return Err(self.key_error(
                k.span().start,
                key,
                format!(
                    "expected [[{key}]] tables, found {}",
                    type_name(v.get_ref())
                ),
            ));
        };
        a.iter()
            .enumerate()
            .map(|(i, item)| match item.get_ref() {
                DeValue::Table(t) => Ok(Table::new(
                    self.src,
                    t,
                    item.span().start,
                    format!("[[{key}]] #{}", i + 1),
                )),
                other => Err(self.src.error(
                    item.span().start,
                    format!(
                        "[[{key}]] #{}: expected a table, found {}",
                        i + 1,
                        type_name(other)
                    ),
                )),
            })
            .collect()
    }

    /// A key's raw presence check with its offset (for "exactly one of" rules).
    pub fn key_offset(&self, key: &str) -> Option<usize> {
        self.table.get_key_value(key).map(|(k, _)| k.span().start)
    }

    /// A string or a number: `gamma = 2.2 | "srgb"`, `fog_color = "auto" | colour`.
    pub fn is_string(&self, key: &str) -> bool {
        matches!(
            self.table.get(key).map(|v| v.get_ref()),
            Some(DeValue::String(_))
        )
    }
}
