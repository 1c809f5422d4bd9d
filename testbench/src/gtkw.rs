//! A GTKWave save file for the waves of a co-simulation: every state register of the file shown
//! by name through the translate filter files of [`crate::enums`] (`pmsim enums --filters DIR
//! --save-file WAVE`, docs/waves.md), so that a user opens `gtkwave -a rtl.gtkw` instead of
//! attaching a filter to each signal by hand. Works on either side's VCD or FST (both carry the
//! same scopes and names); read with `wellen`. Partners: `enums.rs` (the types and the filter
//! files), `cli/enums.rs` (the command).
//!
//! A wave's scopes are instance names (`TOP.pm_controller.u_fg_dir`); the modules behind them
//! come from the RTL's instantiations (`pm_ctrl_fg_dir u_fg_dir (`), read from the same sources
//! as the enum types. A generate block (`g_proc[0]`) stays in its module. An instance name that
//! more than one module instantiates under (`u_proc`: the processor or its test double, in two
//! generate branches) keeps every candidate, and a signal is attached to a filter only when
//! exactly one enum type of the candidates declares it with the signal's width: a signal the
//! file cannot resolve is listed without a filter, never with a wrong one.

use crate::enums::EnumType;
use crate::error::Error;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use wellen::GetItem as _;

/// GTKWave's trace flags (its `analyzer.h`): right-justified hex, and the same through a
/// translate filter file.
const HEX: u32 = 0x22;
const FILE_FILTERED: u32 = 0x2000 | HEX;

/// The RTL's modules (the files' stems) and its instantiations.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Instances {
    pub modules: BTreeSet<String>,
    /// `(parent module, instance name)` -> the modules instantiated under that name.
    pub by_name: BTreeMap<(String, String), BTreeSet<String>>,
}

/// The instantiations in `sources` (`(path, text)`, comments already stripped or not): every
/// `pm_x [#(...)] u_name (` inside `module pm_y ... endmodule`, for the modules named by the
/// files' stems.
pub fn instances(sources: &[(PathBuf, String)]) -> Instances {
    let modules: BTreeSet<String> = sources.iter().map(|(p, _)| crate::enums::stem(p)).collect();
    let mut out = Instances {
        modules: modules.clone(),
        by_name: BTreeMap::new(),
    };
    for (path, text) in sources {
        let parent = crate::enums::stem(path);
        let text = crate::enums::strip_comments(text);
        let words = tokens(&text);
        for (i, w) in words.iter().enumerate() {
            if !modules.contains(*w) || *w == parent || i > 0 && words[i - 1] == "module" {
                continue;
            }
            // Skip a parameter list `#( ... )`, then the instance name and its `(`.
            let mut j = i + 1;
            if words.get(j) == Some(&"#") {
                j += 1;
                let mut depth = 0i32;
                while let Some(t) = words.get(j) {
                    depth += (*t == "(") as i32 - (*t == ")") as i32;
                    j += 1;
                    if depth == 0 {
                        break;
                    }
                }
            }
            match (words.get(j), words.get(j + 1)) {
                (Some(name), Some(&"(")) if is_ident(name) => {
                    out.by_name
                        .entry((parent.clone(), name.to_string()))
                        .or_default()
                        .insert(w.to_string());
                }
                _ => {}
            }
        }
    }
    out
}

fn is_ident(s: &str) -> bool {
    s.chars()
        .next()
        .is_some_and(|c| c.is_alphabetic() || c == '_')
        && s.chars().all(|c| c.is_alphanumeric() || c == '_')
}

/// Identifiers and single punctuation characters, in order.
fn tokens(text: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let mut start = None;
    for (i, c) in text.char_indices() {
        let word = c.is_alphanumeric() || c == '_' || c == '$';
        match (word, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                out.push(&text[s..i]);
                start = None;
            }
            _ => {}
        }
        if !word && !c.is_whitespace() {
            out.push(&text[i..i + c.len_utf8()]);
        }
    }
    if let Some(s) = start {
        out.push(&text[s..]);
    }
    out
}

/// The RTL's enum types and instantiations: what names a wave's state registers.
#[derive(Clone, Debug, Default)]
pub struct StateNames {
    pub enums: Vec<EnumType>,
    pub inst: Instances,
}

impl StateNames {
    /// Read from the `.sv` files of `dir`.
    pub fn of_rtl(dir: &Path) -> Result<Self, Error> {
        let sources = crate::enums::sources(dir)?;
        Ok(Self {
            enums: crate::enums::read(&sources)?,
            inst: instances(&sources),
        })
    }
}

/// One trace of the save file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Trace {
    /// The name as GTKWave lists it: `TOP.pm_controller.phase_q[3:0]`.
    pub name: String,
    /// The filter file attached, if the signal holds an RTL enum type.
    pub filter: Option<PathBuf>,
}

/// The traces of `wave`: the ports of the top scope, then every signal below it that holds an
/// enum type of `enums`, with the filter file `filters/<scope>.<type>.txt` (the names
/// `pmsim enums --filters` writes).
pub fn traces(
    wave: &Path,
    enums: &[EnumType],
    inst: &Instances,
    filters: &Path,
) -> Result<Vec<Trace>, Error> {
    let opts = wellen::LoadOptions::default();
    let header = wellen::viewers::read_header_from_file(wave, &opts).map_err(|e| Error::Rtl {
        path: wave.to_path_buf(),
        msg: format!("not a VCD or FST file this reader takes: {e}"),
    })?;
    let h = &header.hierarchy;
    let mut out = Vec::new();
    // (scope, the modules it may be) depth first, files' order kept.
    let mut stack: Vec<(wellen::ScopeRef, BTreeSet<String>)> =
        h.scopes().map(|s| (s, BTreeSet::new())).collect();
    stack.reverse();
    while let Some((sref, parents)) = stack.pop() {
        let scope: &wellen::Scope = h.get(sref);
        let name = scope.name(h);
        let here = scope_modules(&parents, name, inst);
        for v in scope.vars(h) {
            let var: &wellen::Var = h.get(v);
            let full = match var.index() {
                Some(ix) if var.length().unwrap_or(1) > 1 || ix.msb() != ix.lsb() => {
                    format!("{}[{}:{}]", var.full_name(h), ix.msb(), ix.lsb())
                }
                _ => var.full_name(h),
            };
            let top_port = parents.is_empty() && here.is_empty();
            let filter = enum_of(var.name(h), var.length().unwrap_or(0), &here, enums);
            if top_port || filter.is_some() {
                out.push(Trace {
                    name: full,
                    filter: filter.map(|e| filters.join(format!("{}.{}.txt", e.scope, e.name))),
                });
            }
        }
        let mut kids: Vec<_> = scope.scopes(h).map(|s| (s, here.clone())).collect();
        kids.reverse();
        stack.extend(kids);
    }
    Ok(out)
}

/// The modules a wave scope named `name` may be, inside a scope that may be `parents` (empty:
/// a top scope, `TOP` holding the ports or `TOP.<top>` the module itself): the modules
/// instantiated under that name in any of the parents, or the parents themselves for a scope
/// no instantiation names (a generate block).
pub fn scope_modules(parents: &BTreeSet<String>, name: &str, inst: &Instances) -> BTreeSet<String> {
    if parents.is_empty() {
        return inst
            .modules
            .iter()
            .filter(|m| *m == name)
            .cloned()
            .collect();
    }
    let inner: BTreeSet<String> = parents
        .iter()
        .filter_map(|p| inst.by_name.get(&(p.clone(), name.to_string())))
        .flatten()
        .cloned()
        .collect();
    if inner.is_empty() {
        parents.clone()
    } else {
        inner
    }
}

/// The one enum type that a module of `modules` declares signal `name` (an unpacked array's
/// `[k]` dropped) with, of `width` bits.
pub fn enum_of<'a>(
    name: &str,
    width: u32,
    modules: &BTreeSet<String>,
    enums: &'a [EnumType],
) -> Option<&'a EnumType> {
    let base = name.split(['[', '(']).next().unwrap_or(name);
    let hits: Vec<&EnumType> = enums
        .iter()
        .filter(|e| {
            e.width == width
                && modules
                    .iter()
                    .any(|m| e.signals.iter().any(|s| *s == format!("{m}.{base}")))
        })
        .collect();
    match hits.as_slice() {
        [one] => Some(one),
        _ => None,
    }
}

/// The save file's text: the dump file, then the traces (filters numbered in order of first use).
pub fn save_file(wave: &Path, traces: &[Trace]) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "[*] GTKWave save file written by `pmsim enums --save-file`: the ports, and every \
         state register by name"
    );
    let _ = writeln!(s, "[dumpfile] \"{}\"", wave.display());
    let mut ids: Vec<&Path> = Vec::new();
    for t in traces {
        match &t.filter {
            Some(f) => {
                let id = match ids.iter().position(|p| *p == f.as_path()) {
                    Some(k) => k + 1,
                    None => {
                        ids.push(f);
                        ids.len()
                    }
                };
                let _ = writeln!(s, "@{FILE_FILTERED:x}\n^{id} {}\n{}", f.display(), t.name);
            }
            None => {
                let _ = writeln!(s, "@{HEX:x}\n{}", t.name);
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn src(name: &str, text: &str) -> (PathBuf, String) {
        (PathBuf::from(format!("rtl/{name}.sv")), text.to_string())
    }

    #[test]
    fn instantiations_are_read_with_and_without_parameters() {
        let s = [
            src(
                "pm_top",
                "module pm_top; pm_a u_a (.x(1)); pm_b #(.W(8), .D((2))) u_b ( ); \
                 if (P) begin : g pm_a u_p (); end else begin : h pm_b u_p (); end endmodule",
            ),
            src("pm_a", "module pm_a; endmodule // pm_b u_comment ("),
            src("pm_b", "module pm_b #(parameter W = 1); endmodule"),
        ];
        let i = instances(&s);
        let get = |p: &str, n: &str| {
            i.by_name
                .get(&(p.to_string(), n.to_string()))
                .map(|m| m.iter().cloned().collect::<Vec<_>>())
        };
        assert_eq!(get("pm_top", "u_a"), Some(vec!["pm_a".to_string()]));
        assert_eq!(get("pm_top", "u_b"), Some(vec!["pm_b".to_string()]));
        assert_eq!(
            get("pm_top", "u_p"),
            Some(vec!["pm_a".to_string(), "pm_b".to_string()])
        );
        assert_eq!(get("pm_a", "u_comment"), None);
        assert_eq!(i.by_name.len(), 3);
        assert_eq!(i.modules.len(), 3);
    }

    /// A top that instantiates nothing and that nothing instantiates (a block run on its own)
    /// still gets its states' filter.
    #[test]
    fn a_leaf_top_gets_its_filter() {
        let s = [src(
            "pm_leaf",
            "module pm_leaf; typedef enum logic [1:0] {LA, LB} l_e; l_e st_q; endmodule",
        )];
        let enums = crate::enums::read(&s).unwrap();
        let inst = instances(&s);
        assert!(inst.by_name.is_empty());
        let dir = std::env::temp_dir().join(format!("pm-gtkw-leaf-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let vcd = dir.join("w.vcd");
        std::fs::write(
            &vcd,
            "$timescale 1ps $end\n$scope module TOP $end\n$scope module pm_leaf $end\n\
             $var wire 2 ! st_q [1:0] $end\n$upscope $end\n$upscope $end\n\
             $enddefinitions $end\n#0\nb0 !\n",
        )
        .unwrap();
        let t = traces(&vcd, &enums, &inst, Path::new("/f")).unwrap();
        assert_eq!(
            t,
            [Trace {
                name: "TOP.pm_leaf.st_q[1:0]".to_string(),
                filter: Some(PathBuf::from("/f/pm_leaf.l_e.txt")),
            }]
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A VCD with the same signal name in two instances of different modules: each gets its
    /// own module's filter, an unknown one none.
    #[test]
    fn each_instance_gets_its_own_modules_filter() {
        let s = [
            src(
                "pm_top",
                "module pm_top; typedef enum logic [1:0] {TA, TB} t_e; t_e phase_q; \
                 pm_a u_a (); pm_b u_b (); endmodule",
            ),
            src(
                "pm_a",
                "module pm_a; typedef enum logic [2:0] {AA, AB} a_e; a_e state_q; endmodule",
            ),
            src(
                "pm_b",
                "module pm_b; typedef enum logic [2:0] {BA, BB} b_e; b_e state_q; endmodule",
            ),
        ];
        let enums = crate::enums::read(&s).unwrap();
        let inst = instances(&s);
        let dir = std::env::temp_dir().join(format!("pm-gtkw-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let vcd = dir.join("w.vcd");
        std::fs::write(
            &vcd,
            "$timescale 1ps $end\n$scope module TOP $end\n$var wire 1 ! clk_i $end\n\
             $scope module pm_top $end\n$var wire 2 \" phase_q [1:0] $end\n\
             $scope module u_a $end\n$var wire 3 # state_q [2:0] $end\n$upscope $end\n\
             $scope module u_b $end\n$var wire 3 $ state_q [2:0] $end\n\
             $var wire 2 % other_q [1:0] $end\n$upscope $end\n\
             $upscope $end\n$upscope $end\n$enddefinitions $end\n#0\n0!\nb0 \"\nb0 #\nb0 $\nb0 %\n",
        )
        .unwrap();
        let f = Path::new("/f");
        let t = traces(&vcd, &enums, &inst, f).unwrap();
        let got: Vec<(String, Option<PathBuf>)> = t
            .iter()
            .map(|t| (t.name.clone(), t.filter.clone()))
            .collect();
        assert_eq!(
            got,
            [
                ("TOP.clk_i".to_string(), None),
                (
                    "TOP.pm_top.phase_q[1:0]".to_string(),
                    Some(f.join("pm_top.t_e.txt"))
                ),
                (
                    "TOP.pm_top.u_a.state_q[2:0]".to_string(),
                    Some(f.join("pm_a.a_e.txt"))
                ),
                (
                    "TOP.pm_top.u_b.state_q[2:0]".to_string(),
                    Some(f.join("pm_b.b_e.txt"))
                ),
            ]
        );
        let text = save_file(&vcd, &t);
        assert!(text.contains("@2022\n^2 /f/pm_a.a_e.txt\nTOP.pm_top.u_a.state_q[2:0]\n"));
        assert!(text.contains("@22\nTOP.clk_i\n"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
