//! docs/architecture.md's module map against the tree: every module in `rtl/` has a row, and
//! every partner file a row names exists under its documented name (the layout rule: the RTL
//! module name is the key to its cycle model, stimulus and test).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The backticked cells of the module map's rows, keyed by the module name of the first cell.
fn module_map() -> Vec<(String, Vec<String>)> {
    let doc = std::fs::read_to_string(root().join("docs/architecture.md")).unwrap();
    let start = doc
        .find("## Module map")
        .expect("docs/architecture.md has a module map");
    let mut rows = Vec::new();
    for line in doc[start..].lines().skip(1) {
        if line.starts_with("## ") {
            break;
        }
        let Some(body) = line.strip_prefix("| `") else {
            continue;
        };
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        let module = body.split('`').next().unwrap().to_string();
        let ticked = cells
            .iter()
            .skip(2)
            .flat_map(|c| c.split('`').skip(1).step_by(2))
            .map(str::to_string)
            .collect();
        rows.push((module, ticked));
    }
    rows
}

#[test]
fn every_rtl_module_is_in_the_module_map() {
    let rows = module_map();
    let documented: BTreeSet<&str> = rows.iter().map(|(m, _)| m.as_str()).collect();
    let mut missing = Vec::new();
    for e in std::fs::read_dir(root().join("rtl")).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().to_string();
        if let Some(m) = name.strip_suffix(".sv") {
            if !documented.contains(m) {
                missing.push(m.to_string());
            }
        }
    }
    assert!(
        missing.is_empty(),
        "rtl modules missing from docs/architecture.md: {missing:?}"
    );
    for m in &documented {
        assert!(
            root().join(format!("rtl/{m}.sv")).exists(),
            "docs/architecture.md names {m}, which is not in rtl/"
        );
    }
}

#[test]
fn every_partner_file_exists_under_its_documented_name() {
    let mut missing = Vec::new();
    let mut checked = 0;
    for (module, cells) in module_map() {
        for c in cells {
            let path = if let Some(p) = c.strip_prefix("hw/") {
                format!("model/src/hw/{}", p.split_whitespace().next().unwrap())
            } else if let Some(p) = c.strip_prefix("stim/") {
                format!("testbench/src/stim/{p}")
            } else if let Some(p) = c.strip_prefix("tests/") {
                format!("testbench/tests/{p}")
            } else if c.starts_with("model/") {
                c.clone()
            } else {
                continue;
            };
            checked += 1;
            if !root().join(&path).exists() {
                missing.push(format!("{module}: {path}"));
            }
        }
        // The key: a non-package module's cycle model, stimulus and test carry its name.
        if let Some(x) = module
            .strip_prefix("pm_")
            .filter(|_| !module.ends_with("_pkg"))
        {
            for want in [
                format!("model/src/hw/{x}.rs"),
                format!("testbench/tests/{x}.rs"),
            ] {
                // A processor test double is tested inside the top it stands in for.
                let double = x == "pg_proc_double" && want.starts_with("testbench/tests/");
                if !double && !root().join(&want).exists() {
                    missing.push(format!("{module}: {want} (named after the module)"));
                }
            }
        }
    }
    assert!(
        checked > 30,
        "only {checked} partner paths found: is the table's format intact?"
    );
    assert!(missing.is_empty(), "missing partner files: {missing:#?}");
}
