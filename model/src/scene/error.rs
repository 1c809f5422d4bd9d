//! The scene loader's errors (`docs/scenes.md`; not a seed concept): [`SceneError`], which
//! names the file, the key path and the line, with the locator that turns byte offsets into key
//! paths and key paths into line/column positions of a scene file; and [`OverrideError`] for a
//! malformed `KEY=VALUE` override. Partners: `load.rs`, `builder.rs`, `run.rs` raise them.

use std::fmt;

/// A `KEY=VALUE` override of a `[run]` key that is not one
/// ([`crate::scene::parse_override`]); each names the override as given.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum OverrideError {
    /// No `=`.
    #[error("override {0:?}: expected KEY=VALUE")]
    NoEquals(String),
    /// The part before `=` is empty or not a bare TOML key (letters, digits, `_`).
    #[error("override {given:?}: {key:?} is not a key name")]
    BadKey { given: String, key: String },
    /// Nothing after `=`.
    #[error("override {0:?}: empty value")]
    EmptyValue(String),
}

/// What kind of problem a [`SceneError`] reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SceneErrorKind {
    /// The scene file (or an OBJ file it names) could not be read.
    Io,
    /// The text is not valid TOML.
    Syntax,
    /// Valid TOML that does not fit the format: unknown key, wrong type, missing key.
    Schema,
    /// A NaN or infinite number (TOML allows `inf` and `nan` literals).
    NonFinite,
    /// Degenerate geometry: zero-area or non-planar or non-convex quad, non-positive radius,
    /// singular matrix, empty mesh.
    Degenerate,
    /// A `material` that names no entry of `materials`.
    UnknownMaterial,
    /// An impossible value: zero image size, `k = 0`, reflectance above 1, ...
    Value,
    /// An OBJ file that `tobj` could not load.
    Mesh,
}

/// Why a scene could not be loaded. The message names the scene file, the key path inside it
/// (e.g. `geometry[2].radius`) and, when the key can be found in the text, its line and column.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub struct SceneError {
    /// The scene file (the path given to [`crate::scene::load`] or the `origin` given to
    /// [`crate::scene::parse`]).
    pub file: String,
    /// Key path, e.g. `camera.fov` or `geometry[2].radius`; empty for the whole file.
    pub key: String,
    /// 1-based line of the key (or of the TOML error), when known.
    pub line: Option<usize>,
    /// 1-based column (in characters), when known.
    pub column: Option<usize>,
    /// The kind of problem.
    pub kind: SceneErrorKind,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for SceneError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
            if let Some(column) = self.column {
                write!(f, ":{column}")?;
            }
        }
        if self.key.is_empty() {
            write!(f, ": {}", self.message)
        } else {
            write!(f, ": {}: {}", self.key, self.message)
        }
    }
}

/// Builds errors for one scene text.
pub(crate) struct Ctx<'a> {
    pub file: &'a str,
    pub text: &'a str,
}

impl Ctx<'_> {
    /// An error at `key`, located in the text if the key is written there in block form.
    pub fn err(&self, kind: SceneErrorKind, key: &str, message: impl Into<String>) -> SceneError {
        let (line, column) = match locate(self.text, key) {
            Some((l, c)) => (Some(l), Some(c)),
            None => (None, None),
        };
        SceneError {
            file: self.file.to_string(),
            key: key.to_string(),
            line,
            column,
            kind,
            message: message.into(),
        }
    }

    /// An error reported by `toml` at byte `offset` (its key path is recovered from the text).
    pub fn err_at(&self, kind: SceneErrorKind, offset: Option<usize>, message: &str) -> SceneError {
        let message = message.trim().to_string();
        let (key, line, column) = match offset {
            Some(o) => {
                let (l, c) = line_col(self.text, o);
                let mut key = path_at(self.text, o);
                // "missing field `x`" points at the table: name the key that is missing.
                if let Some(field) = backticked_after(&message, "missing field ") {
                    key = join(&key, field);
                }
                (key, Some(l), Some(c))
            }
            None => (String::new(), None, None),
        };
        SceneError {
            file: self.file.to_string(),
            key,
            line,
            column,
            kind,
            message,
        }
    }
}

fn join(table: &str, key: &str) -> String {
    if table.is_empty() {
        key.to_string()
    } else {
        format!("{table}.{key}")
    }
}

/// The text between the backticks that follow `prefix` in `message`.
fn backticked_after<'m>(message: &'m str, prefix: &str) -> Option<&'m str> {
    let rest = &message[message.find(prefix)? + prefix.len()..];
    let rest = rest.strip_prefix('`')?;
    Some(&rest[..rest.find('`')?])
}

/// 1-based line and character column of byte `offset`.
pub(crate) fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, text[line_start..offset].chars().count() + 1)
}

/// One line of a TOML text as the locator sees it.
enum Line<'a> {
    /// `[name]` (`index` None) or `[[name]]` (the index of this entry).
    Header(&'a str, Option<usize>),
    /// `key = ...`, with the key's character column.
    Key(&'a str, usize),
    /// Blank, comment or continuation line.
    Other,
}

/// Splits the text into lines classified as headers and keys, tracking array-of-tables indices.
fn scan(text: &str) -> Vec<Line<'_>> {
    let mut counts: Vec<(&str, usize)> = Vec::new();
    let mut depth = 0i32; // open brackets of a multi-line value
    let mut out = Vec::new();
    for raw in text.split('\n') {
        let trimmed = raw.trim();
        let line = if depth > 0 || trimmed.is_empty() || trimmed.starts_with('#') {
            Line::Other
        } else if let Some(inner) = trimmed.strip_prefix("[[") {
            let name = inner.split("]]").next().unwrap_or("").trim();
            let index = match counts.iter_mut().find(|(n, _)| *n == name) {
                Some((_, c)) => {
                    *c += 1;
                    *c - 1
                }
                None => {
                    counts.push((name, 1));
                    0
                }
            };
            Line::Header(name, Some(index))
        } else if let Some(inner) = trimmed.strip_prefix('[') {
            Line::Header(inner.split(']').next().unwrap_or("").trim(), None)
        } else if let Some(eq) = trimmed.find('=') {
            let key = trimmed[..eq].trim().trim_matches('"');
            let indent = raw.len() - raw.trim_start().len();
            Line::Key(key, raw[..indent].chars().count() + 1)
        } else {
            Line::Other
        };
        // Track brackets of multi-line arrays, outside strings and comments.
        if !matches!(line, Line::Header(..)) {
            let mut quote = None;
            for ch in raw.chars() {
                match (quote, ch) {
                    (None, '"' | '\'') => quote = Some(ch),
                    (Some(q), c) if c == q => quote = None,
                    (None, '#') => break,
                    (None, '[' | '{') => depth += 1,
                    (None, ']' | '}') => depth -= 1,
                    _ => {}
                }
            }
            depth = depth.max(0);
        }
        out.push(line);
    }
    out
}

fn table_name(name: &str, index: Option<usize>) -> String {
    match index {
        Some(i) => format!("{name}[{i}]"),
        None => name.to_string(),
    }
}

/// The key path (`table` or `table.key`) of the line holding byte `offset`.
pub(crate) fn path_at(text: &str, offset: usize) -> String {
    let (target, _) = line_col(text, offset);
    let mut table = String::new();
    let mut key = None;
    for (i, line) in scan(text).into_iter().enumerate() {
        if i + 1 > target {
            break;
        }
        match line {
            Line::Header(name, index) => {
                table = table_name(name, index);
                key = None;
            }
            Line::Key(k, _) => key = Some(k),
            // A continuation line of a multi-line value belongs to the last key.
            Line::Other => {}
        }
    }
    match key {
        Some(k) => join(&table, k),
        None => table,
    }
}

/// Line and column of `path` (`table`, `table.key` or `table[i].key[...]`) in block-form TOML.
pub(crate) fn locate(text: &str, path: &str) -> Option<(usize, usize)> {
    // Split into the table part and the first key below it; indices after the key are dropped.
    let (table, key) = match path.find('.') {
        Some(dot) => (&path[..dot], Some(&path[dot + 1..])),
        None => (path, None),
    };
    let key = key.map(|k| k.split(['.', '[']).next().unwrap_or(k));
    let mut current = String::new();
    let mut header_line = None;
    for (i, line) in scan(text).into_iter().enumerate() {
        match line {
            Line::Header(name, index) => {
                current = table_name(name, index);
                if current == table {
                    header_line = Some(i + 1);
                    if key.is_none() {
                        return Some((i + 1, 1));
                    }
                }
            }
            Line::Key(k, col) => {
                if current == table && Some(k) == key {
                    return Some((i + 1, col));
                }
                // Top-level keys (no table), e.g. a whole-table key written as `camera = ...`.
                if current.is_empty() && k == table {
                    return Some((i + 1, col));
                }
            }
            Line::Other => {}
        }
    }
    header_line.map(|l| (l, 1))
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "# c\n[camera]\nfov = 3\n\n[[geometry]]\ntype = \"quad\"\n\
                        corners = [\n  [0, 0, 0],\n]\n[[geometry]]\n  radius = 2\n";

    #[test]
    fn locates_keys() {
        assert_eq!(locate(TEXT, "camera.fov"), Some((3, 1)));
        assert_eq!(locate(TEXT, "camera"), Some((2, 1)));
        assert_eq!(locate(TEXT, "geometry[1].radius"), Some((11, 3)));
        assert_eq!(locate(TEXT, "geometry[0].corners[0][1]"), Some((7, 1)));
        // A key that is not written falls back to its table's header.
        assert_eq!(locate(TEXT, "geometry[1].material"), Some((10, 1)));
        assert_eq!(locate(TEXT, "lights[0]"), None);
    }

    #[test]
    fn paths_at_offsets() {
        let at = |line: usize| {
            let offset: usize = TEXT.split('\n').take(line - 1).map(|l| l.len() + 1).sum();
            path_at(TEXT, offset)
        };
        assert_eq!(at(3), "camera.fov");
        assert_eq!(at(5), "geometry[0]");
        assert_eq!(at(8), "geometry[0].corners");
        assert_eq!(at(11), "geometry[1].radius");
        assert_eq!(line_col("ab\ncd", 4), (2, 2));
    }
}
