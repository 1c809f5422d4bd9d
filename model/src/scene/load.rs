//! Loading a scene file: read, parse as TOML, reject non-finite numbers, deserialize and build
//! (`docs/scenes.md`), and the `[run]` overrides of `pmsim render --set` and `pmsim sweep`, which
//! edit the text so that every other key keeps its line number. Partners: `error.rs` (the
//! locator), `builder.rs` (validation and geometry).

use std::path::Path;

use super::builder::Builder;
use super::error::{Ctx, OverrideError, SceneError, SceneErrorKind};
use super::raw::RawScene;
use super::Scene;

/// The scene file's name (for errors) and text.
fn read_text(path: &Path) -> Result<(String, String), SceneError> {
    let file = path.display().to_string();
    match std::fs::read_to_string(path) {
        Ok(text) => Ok((file, text)),
        Err(e) => Err(SceneError {
            file,
            key: String::new(),
            line: None,
            column: None,
            kind: SceneErrorKind::Io,
            message: format!("cannot read the scene file: {e}"),
        }),
    }
}

/// Reads and validates the scene file at `path` (OBJ paths are relative to its directory).
pub fn load(path: &Path) -> Result<Scene, SceneError> {
    let (file, text) = read_text(path)?;
    parse(&text, &file)
}

/// Scene text with `[run]` keys set (a missing `[run]` is added), the rest of the text
/// untouched so that the loader's line numbers stay true for every other key. The one
/// implementation of overrides: `pmsim render --set` and `pmsim sweep` both use it.
pub fn override_run_text(
    text: &str,
    origin: &str,
    settings: &[(String, toml_edit::Value)],
) -> Result<String, SceneError> {
    let bad = |message: String| SceneError {
        file: origin.to_string(),
        key: "run".into(),
        line: None,
        column: None,
        kind: SceneErrorKind::Syntax,
        message,
    };
    let mut doc: toml_edit::DocumentMut = text
        .parse()
        .map_err(|e| bad(format!("the scene is not valid TOML: {e}")))?;
    if !doc.contains_key("run") {
        doc["run"] = toml_edit::table();
    }
    let Some(run) = doc["run"].as_table_like_mut() else {
        return Err(bad("`run` is not a table".into()));
    };
    for (k, v) in settings {
        run.insert(k, toml_edit::Item::Value(v.clone()));
    }
    Ok(doc.to_string())
}

/// `defaults` (`(key, value)` pairs) as `KEY=VALUE` overrides, each left out when `user` sets
/// its key, then `user`'s own in order: the overrides a command with its own defaults over a
/// scene's `[run]` (`pmsim render`, `pmsim cosim frame`) passes to [`load_with_run_overrides`].
/// A key is compared trimmed, as [`parse_override`] reads it.
pub fn with_defaults(defaults: &[(&str, &str)], user: &[String]) -> Vec<String> {
    let key = |s: &str| {
        s.split('=')
            .next()
            .map(str::trim)
            .unwrap_or_default()
            .to_string()
    };
    let mut sets: Vec<String> = defaults
        .iter()
        .filter(|(k, _)| !user.iter().any(|u| key(u) == *k))
        .map(|(k, v)| format!("{k}={v}"))
        .collect();
    sets.extend(user.iter().cloned());
    sets
}

/// A `KEY=VALUE` override as [`override_run_text`] takes it: the value is a TOML literal
/// (`20`, `false`, `"none"`, `[8, 8]`) or a bare word taken as a string.
pub fn parse_override(o: &str) -> Result<(String, toml_edit::Value), OverrideError> {
    let Some((k, v)) = o.split_once('=') else {
        return Err(OverrideError::NoEquals(o.to_string()));
    };
    let (k, v) = (k.trim(), v.trim());
    if k.is_empty() || !k.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
        return Err(OverrideError::BadKey {
            given: o.to_string(),
            key: k.to_string(),
        });
    }
    if v.is_empty() {
        return Err(OverrideError::EmptyValue(o.to_string()));
    }
    let value = v
        .parse::<toml_edit::Value>()
        .unwrap_or_else(|_| toml_edit::Value::from(v));
    Ok((k.to_string(), value))
}

/// Loads `path` with `[run]` keys replaced by `KEY=VALUE` overrides ([`parse_override`]).
/// Unknown keys and bad values are reported by the normal validation, naming `run.KEY`.
pub fn load_with_run_overrides(path: &Path, overrides: &[String]) -> Result<Scene, SceneError> {
    if overrides.is_empty() {
        return load(path);
    }
    let (file, text) = read_text(path)?;
    let settings = overrides
        .iter()
        .map(|o| parse_override(o))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| SceneError {
            file: file.clone(),
            key: "run".into(),
            line: None,
            column: None,
            kind: SceneErrorKind::Value,
            message: e.to_string(),
        })?;
    let lines = text.lines().count();
    let edited = override_run_text(&text, &file, &settings)?;
    parse(&edited, &file).map_err(|mut e| {
        // An overridden key's error is located in the edited text, not the file: name the
        // flag instead of a line the file may not have.
        let from = overrides.iter().zip(&settings).find(|(_, (k, _))| {
            e.key == format!("run.{k}") || e.key.starts_with(&format!("run.{k}."))
        });
        if let Some((given, _)) = from {
            e.line = None;
            e.column = None;
            e.message = format!("{} (from `--set {given}`)", e.message);
        } else if e.line.is_some_and(|l| l > lines) {
            e.line = None;
            e.column = None;
            e.message = format!("{} (in the `--set` overrides)", e.message);
        }
        e
    })
}

/// Parses and validates scene text; `origin` names it in errors and its directory is where OBJ
/// paths are resolved (`parse(text, "scenes/x.toml")` loads meshes from `scenes/`).
pub fn parse(text: &str, origin: &str) -> Result<Scene, SceneError> {
    let ctx = Ctx { file: origin, text };
    let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
        ctx.err_at(
            SceneErrorKind::Syntax,
            e.span().map(|s| s.start),
            e.message(),
        )
    })?;
    check_finite(&ctx, &toml::Value::Table(table), &mut String::new())?;
    let raw: RawScene = toml::from_str(text).map_err(|e| {
        ctx.err_at(
            SceneErrorKind::Schema,
            e.span().map(|s| s.start),
            e.message(),
        )
    })?;
    Builder::new(&ctx, Path::new(origin)).build(&raw)
}

/// First NaN or infinite float anywhere in the document.
fn check_finite(ctx: &Ctx<'_>, v: &toml::Value, path: &mut String) -> Result<(), SceneError> {
    match v {
        toml::Value::Float(f) if !f.is_finite() => Err(ctx.err(
            SceneErrorKind::NonFinite,
            path,
            format!("{f} is not a finite number"),
        )),
        toml::Value::Table(t) => {
            for (k, v) in t {
                let len = path.len();
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(k);
                check_finite(ctx, v, path)?;
                path.truncate(len);
            }
            Ok(())
        }
        toml::Value::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                let len = path.len();
                path.push_str(&format!("[{i}]"));
                check_finite(ctx, v, path)?;
                path.truncate(len);
            }
            Ok(())
        }
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_default_gives_way_to_the_user_s_key_and_the_user_s_come_last() {
        let d = [("k", "50"), ("pixel_samples", "8")];
        let user = vec![" k =20".to_string(), "eye_samples=4".to_string()];
        assert_eq!(
            with_defaults(&d, &user),
            vec!["pixel_samples=8", " k =20", "eye_samples=4"]
        );
        assert_eq!(with_defaults(&d, &[]), vec!["k=50", "pixel_samples=8"]);
        assert_eq!(with_defaults(&[], &user), user);
    }
}
