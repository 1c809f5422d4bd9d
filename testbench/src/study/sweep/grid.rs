//! The grid of `pmsim sweep`: axes of `[run]` keys (and `numerics`) and their values, the
//! points of their product, and each point's scene loaded with its keys overridden.

use super::MAX_POINTS;
use anyhow::{bail, Context, Result};
use pm_model::render::Numerics;
use pm_model::scene::{self, Scene};
use std::path::Path;

/// One value of a grid axis: its text as written and the TOML value it stands for.
#[derive(Clone, Debug)]
pub struct GridValue {
    pub text: String,
    value: toml_edit::Value,
}

impl PartialEq for GridValue {
    /// Values are what was written.
    fn eq(&self, o: &Self) -> bool {
        self.text == o.text
    }
}

/// One axis: a `[run]` key (or `numerics`) and its values.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    pub key: String,
    pub values: Vec<GridValue>,
}

/// A parsed grid spec: the cartesian product of its axes.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    pub axes: Vec<Axis>,
}

/// One grid point: its index in the product (the last axis varies fastest) and its settings.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    pub index: usize,
    /// `(key, value)` per axis, in axis order.
    pub settings: Vec<(String, GridValue)>,
}

impl Point {
    /// `key=value;key=value`.
    pub fn label(&self) -> String {
        self.settings
            .iter()
            .map(|(k, v)| format!("{k}={}", v.text))
            .collect::<Vec<_>>()
            .join(";")
    }
}

/// Split at commas outside brackets, so `tile_size=[8,8],[16,16]` has two values.
fn split_values(s: &str) -> Vec<&str> {
    let (mut out, mut depth, mut start) = (Vec::new(), 0i32, 0);
    for (i, c) in s.char_indices() {
        match c {
            '[' | '{' => depth += 1,
            ']' | '}' => depth -= 1,
            ',' if depth == 0 => {
                out.push(&s[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    out.push(&s[start..]);
    out
}

/// A value's TOML meaning: a TOML literal if it parses as one (`20000`, `0.1`, `true`,
/// `[8, 8]`, `"binned"`), otherwise the bare word as a string (`binned`).
fn toml_value(text: &str) -> toml_edit::Value {
    text.parse::<toml_edit::Value>()
        .unwrap_or_else(|_| toml_edit::Value::from(text))
}

impl Grid {
    /// Parse `key=v1,v2;key=v3,...`. Errors name the offending token.
    pub fn parse(spec: &str) -> Result<Grid> {
        let mut axes: Vec<Axis> = Vec::new();
        for (n, token) in spec.split(';').enumerate() {
            let t = token.trim();
            if t.is_empty() {
                if spec.trim().is_empty() {
                    bail!("--grid: the spec is empty; expected key=v1,v2;key=v3,...");
                }
                bail!(
                    "--grid: token {} is empty (a stray `;`?) in `{spec}`",
                    n + 1
                );
            }
            let Some((key, vals)) = t.split_once('=') else {
                bail!("--grid: token `{t}` has no `=`; expected key=v1,v2,...");
            };
            let key = key.trim();
            if key.is_empty() || !key.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                bail!("--grid: token `{t}`: `{key}` is not a key name");
            }
            if axes.iter().any(|a| a.key == key) {
                bail!("--grid: token `{t}`: key `{key}` is given twice");
            }
            let mut values = Vec::new();
            for v in split_values(vals) {
                let v = v.trim();
                if v.is_empty() {
                    bail!("--grid: token `{t}`: empty value (a stray `,`?)");
                }
                if key == "numerics" && v != "packet" && v != "f64" {
                    bail!("--grid: token `{t}`: numerics is `packet` or `f64`, not `{v}`");
                }
                if values.iter().any(|x: &GridValue| x.text == v) {
                    bail!("--grid: token `{t}`: value `{v}` is given twice");
                }
                values.push(GridValue {
                    text: v.to_string(),
                    value: toml_value(v),
                });
            }
            axes.push(Axis {
                key: key.to_string(),
                values,
            });
        }
        let points = axes
            .iter()
            .try_fold(1usize, |n, a| n.checked_mul(a.values.len()))
            .filter(|&n| n <= MAX_POINTS);
        if points.is_none() {
            bail!("--grid: `{spec}` has more than {MAX_POINTS} points (one render each): split it");
        }
        Ok(Grid { axes })
    }

    /// Number of points (at most [`MAX_POINTS`] for a parsed grid).
    pub fn len(&self) -> usize {
        self.axes
            .iter()
            .try_fold(1usize, |n, a| n.checked_mul(a.values.len()))
            .unwrap_or(usize::MAX)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The points, the last axis varying fastest.
    pub fn points(&self) -> Vec<Point> {
        let n = self.len();
        (0..n)
            .map(|index| {
                let mut rest = index;
                let mut settings = vec![];
                for a in self.axes.iter().rev() {
                    let m = a.values.len();
                    settings.push((a.key.clone(), a.values[rest % m].clone()));
                    rest /= m;
                }
                settings.reverse();
                Point { index, settings }
            })
            .collect()
    }
}

/// The scene text with `[run]` keys set ([`scene::override_run_text`]); `numerics` is not a
/// scene key and is skipped.
pub fn override_run(text: &str, settings: &[(String, GridValue)]) -> Result<String> {
    let keys: Vec<(String, toml_edit::Value)> = settings
        .iter()
        .filter(|(k, _)| k != "numerics")
        .map(|(k, v)| (k.clone(), v.value.clone()))
        .collect();
    Ok(scene::override_run_text(text, "the scene", &keys).map_err(pm_model::Error::from)?)
}

/// The numerics of a point (`packet` unless the grid says otherwise).
pub fn numerics_of(p: &Point) -> Numerics {
    match p.settings.iter().find(|(k, _)| k == "numerics") {
        Some((_, v)) if v.text == "f64" => Numerics::F64,
        _ => Numerics::Packet,
    }
}

/// The method of a point: the combination of irradiance caching, importance sampling and
/// numerics, as the loaded scene has them.
pub fn method_of(s: &Scene, numerics: Numerics) -> String {
    let r = s.run();
    let n = match numerics {
        Numerics::Packet => "packet",
        Numerics::F64 => "f64",
    };
    format!(
        "ic={}/is={}/{n}",
        if r.irradiance_cache { "on" } else { "off" },
        if r.importance_sampling { "on" } else { "off" }
    )
}

/// Load every point's scene before any render: errors name the point and the loader's key.
pub fn load_points(
    scene_path: &Path,
    grid: &Grid,
    size: Option<(u32, u32)>,
) -> Result<Vec<(Point, Scene)>> {
    let text = std::fs::read_to_string(scene_path)
        .with_context(|| format!("reading {}", scene_path.display()))?;
    let origin = scene_path.display().to_string();
    grid.points()
        .into_iter()
        .map(|p| {
            let t = override_run(&text, &p.settings)
                .with_context(|| format!("grid point {} ({})", p.index, p.label()))?;
            let mut s = scene::parse(&t, &origin).map_err(|e| {
                // A key the grid set has no line in the file: name the key alone.
                let overridden = e
                    .key
                    .strip_prefix("run.")
                    .is_some_and(|k| p.settings.iter().any(|(g, _)| g == k));
                if overridden {
                    anyhow::anyhow!(
                        "grid point {} ({}): {}: {}: {}",
                        p.index,
                        p.label(),
                        e.file,
                        e.key,
                        e.message
                    )
                } else {
                    anyhow::anyhow!("grid point {} ({}): {e}", p.index, p.label())
                }
            })?;
            if let Some((w, h)) = size {
                s.set_image_size(w, h);
            }
            Ok((p, s))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::DEFAULT_GRID;
    use super::*;

    #[test]
    fn grid_parses_into_a_cartesian_product() {
        let g = Grid::parse("k=20,50; numerics=packet,f64 ;tile_size=[8,8],[16,16]").unwrap();
        assert_eq!(g.axes.len(), 3);
        assert_eq!(g.len(), 8);
        let p = g.points();
        assert_eq!(p[0].label(), "k=20;numerics=packet;tile_size=[8,8]");
        assert_eq!(p[1].label(), "k=20;numerics=packet;tile_size=[16,16]");
        assert_eq!(p[7].label(), "k=50;numerics=f64;tile_size=[16,16]");
        assert_eq!(numerics_of(&p[2]), Numerics::F64);
        assert_eq!(numerics_of(&p[0]), Numerics::Packet);
        assert!(p.iter().enumerate().all(|(i, x)| x.index == i));
        let d = Grid::parse(DEFAULT_GRID).unwrap();
        assert_eq!(d.len(), 144);
    }

    #[test]
    fn bad_grid_specs_name_the_token() {
        let err = |s: &str| format!("{:#}", Grid::parse(s).unwrap_err());
        assert!(
            err("k=20;;k2=1").contains("token 2 is empty"),
            "{}",
            err("k=20;;k2=1")
        );
        assert!(err("k20").contains("`k20` has no `=`"));
        assert!(err("k=20,,50").contains("token `k=20,,50`: empty value"));
        assert!(err("=5").contains("`` is not a key name"));
        assert!(err("k=1;k=2").contains("key `k` is given twice"));
        assert!(err("numerics=packet,f32").contains("not `f32`"));
        assert!(err("k=3,3").contains("value `3` is given twice"));
        assert!(err("").contains("the spec is empty"));
    }

    #[test]
    fn overrides_replace_and_add_run_keys() {
        let g = Grid::parse("k=7;reorder=none;eps_max=0.3;numerics=f64").unwrap();
        let text = "[camera]\nposition = [0, 0, 1]\n\n[run]\nk = 50 # comment\n";
        let t = override_run(text, &g.points()[0].settings).unwrap();
        let v: toml_edit::DocumentMut = t.parse().unwrap();
        let run = v["run"].as_table().unwrap();
        assert_eq!(run["k"].as_integer(), Some(7));
        assert_eq!(run["reorder"].as_str(), Some("none"));
        assert_eq!(run["eps_max"].as_float(), Some(0.3));
        assert!(!run.contains_key("numerics"));
        assert_eq!(run.len(), 3);
        // No [run] table: one is added.
        let t = override_run("[camera]\nposition = [0, 0, 1]\n", &g.points()[0].settings).unwrap();
        let v: toml_edit::DocumentMut = t.parse().unwrap();
        assert_eq!(v["run"]["k"].as_integer(), Some(7));
    }
}
