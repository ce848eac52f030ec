//! From TOML text to a [`Case`], through the types' derived `Deserialize`.
//!
//! The text's table gets the `--set` overrides, then is laid over
//! [`Case::defaults`] for its geometry kind, so that every key is present and serde
//! reads a complete case. The types' `deny_unknown_fields` rejects what the schema
//! lacks; [`serde_path_to_error`] gives the dotted key of any error; the key's place
//! in the file, kept by also parsing the text as a [`DeTable`] (which keeps spans),
//! gives the line, unless a `--set` gave the value.
//!
//! serde reads the table through [`ValueDeserializer`], whose error type keeps an
//! unknown key or name apart from its list of allowed ones; toml's own error has
//! only the sentence, and "did you mean" needs both.

use super::{
    Case, CaseError, Channel, DamBreak, Film, GeometryKind, Hydrostatic, Origin, Position, Tank,
};
use serde::de::value::{MapDeserializer, SeqDeserializer};
use serde::de::{self, Deserializer, Expected, IntoDeserializer, Unexpected, Visitor};
use std::fmt::Display;
use std::path::Path;
use toml::de::{DeTable, DeValue};
use toml::{Table, Value};

/// Reads, defaults and validates a case. `file` is where `text` came from, if a
/// file: errors then name it and the line of the key at fault.
pub(super) fn read(
    text: &str,
    file: Option<&Path>,
    overrides: &[(String, String)],
) -> Result<Case, CaseError> {
    let places = Places::parse(text, file, overrides)?;
    let mut table: Table = text.parse().map_err(|e| places.syntax(&e))?;
    let file_is_empty = table.is_empty();
    for (key, value) in overrides {
        set(&mut table, key, value).map_err(|e| places.locate(e))?;
    }
    conflicts(&table).map_err(|e| places.locate(e))?;

    let kind = match table
        .get("geometry")
        .and_then(Value::as_table)
        .and_then(|g| g.get("kind"))
    {
        None => GeometryKind::DamBreak,
        Some(kind) => deserialize(kind.clone(), &["geometry", "kind"]).map_err(|e| places.at(e))?,
    };
    let mut merged = defaults_table(kind);
    lay_over(&mut merged, table);
    check_geometry(kind, &merged).map_err(|e| places.at(e))?;
    let mut case: Case = deserialize(Value::Table(merged), &[]).map_err(|e| places.at(e))?;

    if case.eos.sound_speed.is_some() {
        // What the solver uses, so that the resolved case says it.
        case.eos.stiffness = super::Stiffness::Constant;
    }
    let sets = |key: &str| overrides.iter().any(|(k, _)| k.trim() == key);
    if sets("time.end") && !sets("output.snapshots") {
        case.output.snapshots.retain(|&t| t <= case.time.end);
    }
    case.validate().map_err(|e| places.locate(e))?;
    // Last, so that a bad `--set` is named first.
    if let (Some(path), true) = (file, file_is_empty) {
        return Err(CaseError::invalid(
            "case file",
            format!(
                "`{}` sets no key; a case file must describe its case (start from \
                 `sphlab default-case > my_case.toml`, or copy one of cases/)",
                path.display()
            ),
        ));
    }
    Ok(case)
}

/// Keys the file (with its `--set`s) gives together although one overrides the
/// other: `eos.sound_speed` sets a constant stiffness `B = ρ0 c0²/γ`, so it cannot
/// stand with `eos.stiffness = "depth"`.
fn conflicts(table: &Table) -> Result<(), CaseError> {
    let Some(eos) = table.get("eos").and_then(Value::as_table) else {
        return Ok(());
    };
    let depth = eos.get("stiffness").and_then(Value::as_str) == Some("depth");
    if eos.contains_key("sound_speed") && depth {
        return Err(CaseError::invalid(
            "eos.sound_speed",
            "sets a constant stiffness B = rho0 c0^2 / gamma, which eos.stiffness = \
             \"depth\" contradicts; give either eos.sound_speed (with stiffness = \
             \"constant\" or no stiffness key) or eos.stiffness = \"depth\" with \
             eos.stiffness_factor",
        ));
    }
    Ok(())
}

/// [`Case::defaults`] as a TOML table.
fn defaults_table(kind: GeometryKind) -> Table {
    // A `Case` holds only strings, numbers, booleans, arrays and tables, and its
    // optional fields are skipped when `None`, so it always serialises to TOML.
    Table::try_from(Case::defaults(kind)).expect("a Case serialises to a TOML table")
}

/// Sets every key of `top` in `base`, into sub-tables where both have a table.
fn lay_over(base: &mut Table, top: Table) {
    for (key, value) in top {
        match (base.get_mut(&key), value) {
            (Some(Value::Table(base)), Value::Table(top)) => lay_over(base, top),
            (_, value) => {
                base.insert(key, value);
            }
        }
    }
}

/// Reads `[geometry]` (less its `kind`) as the struct of its kind.
///
/// serde reads an internally tagged enum from a buffered copy of the table, which
/// loses the key of an error below it; reading the kind's struct directly keeps it
/// (`geometry.tank_lenght`, not `geometry`), so the case itself can no longer fail
/// there.
fn check_geometry(kind: GeometryKind, merged: &Table) -> Result<(), Located> {
    let mut geometry = merged
        .get("geometry")
        .cloned()
        .unwrap_or(Value::Table(Table::new()));
    if let Value::Table(table) = &mut geometry {
        table.remove("kind");
    }
    let at = &["geometry"];
    let checked = match kind {
        GeometryKind::DamBreak => deserialize::<DamBreak>(geometry, at).map(drop),
        GeometryKind::Hydrostatic => deserialize::<Hydrostatic>(geometry, at).map(drop),
        GeometryKind::Tank => deserialize::<Tank>(geometry, at).map(drop),
        GeometryKind::Film => deserialize::<Film>(geometry, at).map(drop),
        GeometryKind::Channel => deserialize::<Channel>(geometry, at).map(drop),
    };
    checked.map_err(|mut located| {
        // The struct does not know the tag, which is allowed here too.
        if let (
            CaseError::UnknownKey {
                allowed,
                suggestion,
                ..
            },
            Some(Step::Key(unknown)),
        ) = (&mut located.error, located.path.last())
        {
            *allowed = format!("kind, {allowed}");
            if suggestion.is_none() {
                *suggestion = nearest(unknown, &["kind"]);
            }
        }
        located
    })
}

/// Sets `key` (a dotted path) to `value` in `root`, for `--set KEY=VALUE`. Keys the
/// schema lacks are left for serde to reject with the others.
fn set(root: &mut Table, key: &str, value: &str) -> Result<(), CaseError> {
    let parts: Vec<&str> = key.split('.').map(str::trim).collect();
    if parts.iter().any(|part| part.is_empty()) {
        // An empty key cannot be named; the `--set` argument is.
        let named = if key.trim().is_empty() { "--set" } else { key };
        return Err(CaseError::invalid(
            named,
            "a --set key is a dotted path of names, e.g. time.end",
        ));
    }
    if let [top] = parts.as_slice() {
        if defaults_table(GeometryKind::DamBreak)
            .get(*top)
            .is_some_and(Value::is_table)
        {
            return Err(CaseError::invalid(
                key,
                format!("is a section; set one of its keys instead, e.g. {top}.<key>=VALUE"),
            ));
        }
    }
    let Some((last, sections)) = parts.split_last() else {
        // `str::split` yields at least one part, so this is only for completeness.
        return Err(CaseError::invalid(key, "a --set key must not be empty"));
    };
    let mut table = root;
    for (depth, part) in sections.iter().enumerate() {
        let entry = table
            .entry(part.to_string())
            .or_insert_with(|| Value::Table(Table::new()));
        table = match entry {
            Value::Table(t) => t,
            other => {
                return Err(CaseError::invalid(
                    key,
                    format!(
                        "unknown key: {} holds {}, not a table of keys",
                        parts[..=depth].join("."),
                        describe(other)
                    ),
                ))
            }
        };
    }
    table.insert(last.to_string(), parse_value(value));
    Ok(())
}

/// A `--set` value: TOML if it parses as one, else the bare string.
fn parse_value(text: &str) -> Value {
    format!("v = {text}")
        .parse::<Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| Value::String(text.to_owned()))
}

fn describe(value: &Value) -> String {
    match value {
        Value::String(s) => format!("string {s:?}"),
        Value::Integer(i) => format!("integer {i}"),
        Value::Float(x) => format!("float {x}"),
        Value::Boolean(b) => format!("boolean {b}"),
        Value::Datetime(d) => format!("datetime {d}"),
        Value::Array(_) => "an array".to_owned(),
        Value::Table(_) => "a table".to_owned(),
    }
}

/// One step of a key's path: a key in a table or an index into an array.
#[derive(Clone, Debug, PartialEq)]
enum Step {
    Key(String),
    Index(usize),
}

/// A path as the dotted key the messages use: `output.snapshots[1]`.
fn dotted(path: &[Step]) -> String {
    let mut key = String::new();
    for step in path {
        match step {
            Step::Key(k) if key.is_empty() => key.push_str(k),
            Step::Key(k) => {
                key.push('.');
                key.push_str(k);
            }
            Step::Index(i) => key.push_str(&format!("[{i}]")),
        }
    }
    key
}

/// An error of the reader with the path of the key it is about.
struct Located {
    path: Vec<Step>,
    error: CaseError,
}

/// Deserializes a `T` from `value`, which sits at `at` in the case.
fn deserialize<T: de::DeserializeOwned>(value: Value, at: &[&str]) -> Result<T, Located> {
    serde_path_to_error::deserialize(ValueDeserializer(value)).map_err(|e| {
        let mut path: Vec<Step> = at.iter().map(|k| Step::Key((*k).to_owned())).collect();
        path.extend(e.path().iter().filter_map(|segment| match segment {
            serde_path_to_error::Segment::Map { key } => Some(Step::Key(key.clone())),
            serde_path_to_error::Segment::Seq { index } => Some(Step::Index(*index)),
            // Enum variants and non-string keys do not occur in a case's tables.
            _ => None,
        }));
        let key = dotted(&path);
        let error = match e.into_inner() {
            DeError::UnknownKey {
                key: unknown,
                allowed,
            } => CaseError::UnknownKey {
                key,
                allowed: allowed.join(", "),
                suggestion: nearest(&unknown, allowed),
            },
            DeError::UnknownName { name, allowed } => {
                let hint = super::did_you_mean(nearest(&name, allowed).as_deref());
                CaseError::Invalid {
                    key,
                    message: format!(
                        "unknown value {name:?}, {hint}allowed: {}",
                        allowed.join(", ")
                    ),
                }
            }
            DeError::Message(message) => CaseError::Invalid { key, message },
        };
        Located { path, error }
    })
}

/// The allowed word closest to `word`, if close enough to be what was meant.
fn nearest(word: &str, allowed: &[&str]) -> Option<String> {
    // Jaro-Winkler weighs a shared prefix, so `cubic` finds `cubic_spline`; 0.8 keeps
    // unrelated words (`gaussian`, `stop`) from suggesting anything.
    allowed
        .iter()
        .map(|&candidate| (strsim::jaro_winkler(word, candidate), candidate))
        .filter(|&(score, _)| score >= 0.8)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, candidate)| candidate.to_owned())
}

/// Where the keys of one reading came from: the file's own places, and the `--set`s.
struct Places<'a> {
    text: &'a str,
    file: Option<&'a Path>,
    spans: DeTable<'a>,
    overrides: &'a [(String, String)],
}

impl<'a> Places<'a> {
    fn parse(
        text: &'a str,
        file: Option<&'a Path>,
        overrides: &'a [(String, String)],
    ) -> Result<Self, CaseError> {
        let spans = DeTable::parse(text)
            .map_err(|e| syntax_error(text, file, &e))?
            .into_inner();
        Ok(Self {
            text,
            file,
            spans,
            overrides,
        })
    }

    fn syntax(&self, error: &toml::de::Error) -> CaseError {
        syntax_error(self.text, self.file, error)
    }

    /// `error` with where its key was given, found from its dotted key.
    fn locate(&self, error: CaseError) -> CaseError {
        let path: Vec<Step> = match error.key() {
            Some(key) => key
                .split('.')
                .map(|k| Step::Key(k.trim().to_owned()))
                .collect(),
            None => return error,
        };
        self.at(Located { path, error })
    }

    /// The error with its origin: the last `--set` that gave the key (or a table
    /// above or below it), else the key's place in the file. A key neither gave
    /// took its default: the message names the file, if any, without a line.
    fn at(&self, Located { path, error }: Located) -> CaseError {
        match self.origin(&path) {
            Some(origin) => CaseError::At {
                origin,
                error: Box::new(error),
            },
            None => error,
        }
    }

    fn origin(&self, path: &[Step]) -> Option<Origin> {
        let from_set = self.overrides.iter().rev().find(|(key, _)| {
            !path.is_empty()
                && key
                    .split('.')
                    .map(str::trim)
                    .zip(path)
                    .all(|(k, step)| *step == Step::Key(k.to_owned()))
        });
        if let Some((key, value)) = from_set {
            return Some(Origin::Set {
                key: key.trim().to_owned(),
                value: value.clone(),
            });
        }
        Some(Origin::File {
            path: self.file?.to_owned(),
            position: span_of(&self.spans, path).map(|start| position(self.text, start)),
        })
    }
}

/// A syntax error of `text`: toml's message, which shows the line, and the file's
/// place where there is a file.
fn syntax_error(text: &str, file: Option<&Path>, error: &toml::de::Error) -> CaseError {
    let parse = CaseError::Parse {
        message: error.to_string().trim_end().to_owned(),
    };
    match file {
        None => parse,
        Some(path) => CaseError::At {
            origin: Origin::File {
                path: path.to_owned(),
                position: error.span().map(|span| position(text, span.start)),
            },
            error: Box::new(parse),
        },
    }
}

/// Line and column, from 1, of a byte offset into `text`.
fn position(text: &str, offset: usize) -> Position {
    let before = text.get(..offset).unwrap_or(text);
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    Position {
        line: before.matches('\n').count() + 1,
        column: before[line_start..].chars().count() + 1,
    }
}

/// Where the last step of `path` is written in the file: the key of a table entry,
/// the item of an array. `None` when the file does not give it.
fn span_of(table: &DeTable<'_>, path: &[Step]) -> Option<usize> {
    let (Step::Key(first), rest) = path.split_first()? else {
        return None;
    };
    let (key, value) = table.get_key_value(first.as_str())?;
    let mut start = key.span().start;
    let mut value: &DeValue<'_> = value.get_ref();
    for step in rest {
        let next = match (step, value) {
            (Step::Key(k), DeValue::Table(t)) => {
                let (key, next) = t.get_key_value(k.as_str())?;
                start = key.span().start;
                next
            }
            (Step::Index(i), DeValue::Array(items)) => {
                let item = items.get(*i)?;
                start = item.span().start;
                item
            }
            _ => return None,
        };
        value = next.get_ref();
    }
    Some(start)
}

/// Why serde could not read a value, with the unknown word and its allowed ones
/// kept apart for "did you mean".
#[derive(Debug, thiserror::Error)]
enum DeError {
    #[error("unknown key `{key}`")]
    UnknownKey {
        key: String,
        allowed: &'static [&'static str],
    },
    #[error("unknown value {name:?}")]
    UnknownName {
        name: String,
        allowed: &'static [&'static str],
    },
    #[error("{0}")]
    Message(String),
}

impl de::Error for DeError {
    fn custom<T: Display>(message: T) -> Self {
        Self::Message(message.to_string())
    }

    fn invalid_type(got: Unexpected<'_>, expected: &dyn Expected) -> Self {
        Self::Message(format!(
            "expected {}, got {}",
            plain_expected(expected),
            plain_unexpected(got)
        ))
    }

    fn invalid_value(got: Unexpected<'_>, expected: &dyn Expected) -> Self {
        Self::invalid_type(got, expected)
    }

    fn unknown_field(key: &str, allowed: &'static [&'static str]) -> Self {
        Self::UnknownKey {
            key: key.to_owned(),
            allowed,
        }
    }

    fn unknown_variant(name: &str, allowed: &'static [&'static str]) -> Self {
        Self::UnknownName {
            name: name.to_owned(),
            allowed,
        }
    }
}

/// serde's name for what a visitor wanted, in a case file's words.
fn plain_expected(expected: &dyn Expected) -> String {
    let expected = expected.to_string();
    match expected.as_str() {
        "f32" | "f64" => "a number".to_owned(),
        "u8" => "an integer in [0, 255]".to_owned(),
        "u16" => "an integer in [0, 65535]".to_owned(),
        "u32" => format!("an integer in [0, {}]", u32::MAX),
        "u64" | "usize" => "an integer >= 0".to_owned(),
        "a boolean" => "true or false".to_owned(),
        "a sequence" => "an array".to_owned(),
        s if s.starts_with("struct ") => "a table".to_owned(),
        _ => expected,
    }
}

fn plain_unexpected(got: Unexpected<'_>) -> String {
    match got {
        Unexpected::Bool(b) => format!("boolean {b}"),
        Unexpected::Signed(i) => format!("integer {i}"),
        Unexpected::Unsigned(i) => format!("integer {i}"),
        Unexpected::Float(x) => format!("float {x}"),
        Unexpected::Str(s) => format!("string {s:?}"),
        Unexpected::Seq => "an array".to_owned(),
        Unexpected::Map => "a table".to_owned(),
        other => other.to_string(),
    }
}

/// A TOML value as a serde deserializer with [`DeError`] for its errors.
struct ValueDeserializer(Value);

impl<'de> IntoDeserializer<'de, DeError> for ValueDeserializer {
    type Deserializer = Self;

    fn into_deserializer(self) -> Self {
        self
    }
}

impl<'de> Deserializer<'de> for ValueDeserializer {
    type Error = DeError;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        match self.0 {
            Value::String(s) => visitor.visit_string(s),
            Value::Integer(i) => visitor.visit_i64(i),
            Value::Float(x) => visitor.visit_f64(x),
            Value::Boolean(b) => visitor.visit_bool(b),
            Value::Datetime(d) => Err(de::Error::invalid_type(
                Unexpected::Other(&format!("datetime {d}")),
                &visitor,
            )),
            Value::Array(items) => {
                SeqDeserializer::new(items.into_iter().map(Self)).deserialize_any(visitor)
            }
            Value::Table(table) => {
                MapDeserializer::new(table.into_iter().map(|(k, v)| (k, Self(v))))
                    .deserialize_any(visitor)
            }
        }
    }

    // A key that is present holds a value: `None` is a key left out, which the
    // derive handles.
    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, DeError> {
        visitor.visit_some(self)
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes
        byte_buf unit unit_struct newtype_struct seq tuple tuple_struct map struct enum
        identifier ignored_any
    }
}
