//! The recording reader (`pm_model::render::streams::read`, docs/streams.md "What a reader
//! checks") on corrupted recordings: the regression fixtures of issue 13's findings 1-3, 9-12
//! (each a named test built from one real recording by one edit), and fuzzers that feed
//! mutated lines, mutated manifests and arbitrary bytes, asserting a clean error (never a
//! panic). CI runs a fixed budget of cases; `PM_FUZZ_CASES=N` runs more.

mod common;

use pm_model::render::driver::{self, Quiet};
use pm_model::render::streams::{self, fnv1a64, from_hex, to_hex, StreamsError};
use pm_model::render::Numerics;
use proptest::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// A small real recording (one 16 x 16 tile of the Cornell box, 2 final-gather rays), made once.
fn recording() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/cornell_box.toml");
        let mut s = pm_model::scene::load_with_run_overrides(
            &scene,
            &["final_gather_rays=2".into(), "global_photons=3000".into()],
        )
        .unwrap_or_else(|e| panic!("{e}"));
        s.set_image_size(16, 16);
        let dir = std::env::temp_dir().join(format!("pmsim-streams-fuzz-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        driver::run(&s, Numerics::Packet, Some(&dir), &Quiet).unwrap_or_else(|e| panic!("{e}"));
        dir
    })
}

/// A fresh copy of the recording to corrupt.
fn copy(name: &str) -> PathBuf {
    let src = recording();
    let dst = std::env::temp_dir().join(format!(
        "pmsim-streams-{name}-{}-{:?}",
        std::process::id(),
        std::thread::current().id()
    ));
    let _ = std::fs::remove_dir_all(&dst);
    std::fs::create_dir_all(&dst).unwrap();
    for e in std::fs::read_dir(src).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), dst.join(e.file_name())).unwrap();
    }
    dst
}

fn read_text(dir: &Path, file: &str) -> String {
    std::fs::read_to_string(dir.join(file)).unwrap()
}

/// Replace line `n` (0-based) of `file` by `f(line)`.
fn edit_line(dir: &Path, file: &str, n: usize, f: impl FnOnce(&str) -> String) {
    let t = read_text(dir, file);
    let mut lines: Vec<String> = t.lines().map(String::from).collect();
    lines[n] = f(&lines[n]);
    std::fs::write(dir.join(file), lines.join("\n") + "\n").unwrap();
}

fn edit_json_line(dir: &Path, file: &str, n: usize, f: impl FnOnce(&mut serde_json::Value)) {
    edit_line(dir, file, n, |l| {
        let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
        f(&mut v);
        v.to_string()
    });
}

fn edit_manifest(dir: &Path, f: impl FnOnce(&mut serde_json::Value)) {
    let mut v: serde_json::Value = serde_json::from_str(&read_text(dir, "manifest.json")).unwrap();
    f(&mut v);
    std::fs::write(dir.join("manifest.json"), v.to_string()).unwrap();
}

/// The reader's error, which must name `needle` (a file, line or field).
fn err(dir: &Path, needles: &[&str]) -> String {
    let e = match streams::read(dir) {
        Ok(_) => panic!("{}: the corrupted recording was accepted", dir.display()),
        Err(e) => e.to_string(),
    };
    for n in needles {
        assert!(e.contains(n), "the error `{e}` does not name `{n}`");
    }
    let _ = std::fs::remove_dir_all(dir);
    e
}

#[test]
fn the_recording_reads_and_adds_up() {
    let r = streams::read(recording()).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(r.manifest.tiles, 1);
    let n = |s| r.words[&s].len();
    use pm_model::render::Stream::*;
    assert!(n(RcPg) > 0 && n(CtrlPg) > 0);
    assert_eq!(n(PgCtrl), n(RcPg) + n(CtrlPg));
    assert!(r.maps.contains_key("global"));
}

/// Set bit `bit` of line `n`'s word in `file`.
fn set_bit(dir: &Path, file: &str, n: usize, bit: usize) {
    edit_json_line(dir, file, n, |v| {
        let w = v["width"].as_u64().unwrap() as usize;
        let mut b = from_hex(v["hex"].as_str().unwrap(), w).unwrap();
        b.set(bit, true);
        v["hex"] = to_hex(&b, w).into();
    });
}

// Finding 1: a word with an out-of-range field, non-zero padding, swapped stream files.
#[test]
fn a_negative_binary16_weight_is_refused_with_file_line_and_field() {
    let p = pm_model::params::Params::HARDWARE;
    let l = pm_model::catalog::find(&p, "rc_fg_hit").unwrap();
    let w = l.field("w_acc").unwrap();
    let sign = w.leaves()[0].offset + 15;
    let d = copy("neg");
    set_bit(&d, "rc_to_pg.jsonl", 3, sign);
    err(&d, &["rc_to_pg.jsonl:4", "hex", "rc_fg_hit"]);
}

#[test]
fn non_zero_bus_padding_is_refused() {
    let d = copy("pad");
    // The widest request variant is shorter than the 218-bit bus.
    set_bit(&d, "ctrl_to_pg.jsonl", 0, 217);
    err(&d, &["ctrl_to_pg.jsonl:1", "hex"]);
}

#[test]
fn swapped_stream_files_are_refused() {
    let d = copy("swap");
    std::fs::rename(d.join("rc_to_pg.jsonl"), d.join("tmp")).unwrap();
    std::fs::rename(d.join("ctrl_to_pg.jsonl"), d.join("rc_to_pg.jsonl")).unwrap();
    std::fs::rename(d.join("tmp"), d.join("ctrl_to_pg.jsonl")).unwrap();
    err(&d, &["ctrl_to_pg.jsonl:1", "width"]);
}

// Findings 2 and 3: a huge tile or width is refused before any allocation.
#[test]
fn a_tile_beyond_the_manifest_is_refused() {
    let d = copy("tile");
    edit_json_line(&d, "rc_to_pg.jsonl", 0, |v| {
        v["tile"] = 4294967295u64.into()
    });
    err(&d, &["rc_to_pg.jsonl:1", "tile"]);
}

#[test]
fn a_huge_width_is_refused() {
    for w in [
        serde_json::json!(1e15),
        serde_json::json!(1_000_000_000_000_000u64),
    ] {
        let d = copy("width");
        edit_json_line(&d, "rc_to_pg.jsonl", 0, |v| v["width"] = w.clone());
        err(&d, &["rc_to_pg.jsonl:1", "width"]);
    }
}

// Finding 9: pg_to_ctrl is read and checked.
#[test]
fn a_garbage_or_truncated_or_missing_result_line_is_refused() {
    let d = copy("garbage");
    edit_line(&d, "pg_to_ctrl.jsonl", 2, |_| "garbage".into());
    err(&d, &["pg_to_ctrl.jsonl:3"]);
    let d = copy("trunc");
    edit_line(&d, "pg_to_ctrl.jsonl", 2, |l| l[..l.len() / 2].into());
    err(&d, &["pg_to_ctrl.jsonl:3"]);
    let d = copy("dropped");
    let t = read_text(&d, "pg_to_ctrl.jsonl");
    let n = t.lines().count();
    let kept: Vec<&str> = t.lines().take(n - 1).collect();
    std::fs::write(d.join("pg_to_ctrl.jsonl"), kept.join("\n") + "\n").unwrap();
    err(&d, &["pg_to_ctrl.jsonl", "results"]);
}

#[test]
fn a_final_gather_result_for_another_pixel_is_refused() {
    // Two final-gather results swapped (each valid on its own) no longer answer their hits
    // in order, unless they answer the same pixel; swap the first with one of another pixel.
    let d = copy("order");
    let t = read_text(&d, "pg_to_ctrl.jsonl");
    let mut lines: Vec<String> = t.lines().map(String::from).collect();
    let hexes: Vec<String> = lines
        .iter()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).unwrap()["hex"]
                .as_str()
                .unwrap()
                .to_string()
        })
        .collect();
    let fg: Vec<usize> = lines
        .iter()
        .enumerate()
        .filter(|(_, l)| l.contains("pg_res_fg"))
        .map(|(i, _)| i)
        .collect();
    // The low digits hold the type code, tag and pixel offset.
    let low = |i: usize| &hexes[i][hexes[i].len() - 4..];
    let (a, b) = (
        fg[0],
        *fg.iter().rev().find(|&&i| low(i) != low(fg[0])).unwrap(),
    );
    let (la, lb) = (lines[a].clone(), lines[b].clone());
    let swap = |l: &str, other: &str| {
        let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
        let o: serde_json::Value = serde_json::from_str(other).unwrap();
        v["hex"] = o["hex"].clone();
        v.to_string()
    };
    lines[a] = swap(&la, &lb);
    lines[b] = swap(&lb, &la);
    std::fs::write(d.join("pg_to_ctrl.jsonl"), lines.join("\n") + "\n").unwrap();
    err(&d, &["pg_to_ctrl.jsonl", "final-gather result"]);
}

// Finding 10: the manifest is required and checked.
#[test]
fn a_missing_unparseable_or_wrong_manifest_is_refused() {
    let d = copy("nomanifest");
    std::fs::remove_file(d.join("manifest.json")).unwrap();
    err(&d, &["manifest.json"]);
    let d = copy("badjson");
    std::fs::write(d.join("manifest.json"), "{ not json").unwrap();
    err(&d, &["manifest.json"]);
    type Edit = fn(&mut serde_json::Value);
    let edits: [(&str, Edit, &str); 9] = [
        (
            "format",
            |v| v["format"] = "pmsim-streams-1".into(),
            "format",
        ),
        ("kstr", |v| v["k"] = "fifty".into(), "manifest.json"),
        ("k0", |v| v["k"] = 0.into(), "k:"),
        ("k100", |v| v["k"] = 100.into(), "k:"),
        ("rneg", |v| v["max_radius"] = (-1.0).into(), "max_radius"),
        ("r0", |v| v["max_radius"] = 0.0.into(), "max_radius"),
        ("rhuge", |v| v["max_radius"] = 1e30.into(), "max_radius"),
        ("cj0", |v| v["c_j_theta"] = 0.into(), "c_j_theta"),
        ("tiles0", |v| v["tiles"] = 0.into(), "tiles"),
    ];
    for (name, f, needle) in edits {
        let d = copy(name);
        edit_manifest(&d, f);
        err(&d, &["manifest.json", needle]);
    }
    let d = copy("unknown");
    edit_manifest(&d, |v| v["extra"] = 1.into());
    err(&d, &["manifest.json", "extra"]);
}

// Finding 11: a listed map that is gone.
#[test]
fn a_deleted_map_is_refused() {
    let d = copy("nomap");
    std::fs::remove_file(d.join("global.pmkd")).unwrap();
    err(&d, &["global.pmkd"]);
}

// Finding 12: line fields, and the map's checksum.
#[test]
fn bad_line_fields_are_refused_naming_the_field() {
    type Edit = fn(&mut serde_json::Value);
    let edits: [(&str, Edit, &str); 7] = [
        ("hexempty", |v| v["hex"] = "".into(), "hex"),
        ("hex1", |v| v["hex"] = "1".into(), "hex"),
        (
            "hexzeros",
            |v| v["hex"] = format!("{}{}", "0".repeat(100), v["hex"].as_str().unwrap()).into(),
            "hex",
        ),
        (
            "hexupper",
            |v| {
                v["hex"] = v["hex"]
                    .as_str()
                    .unwrap()
                    .to_uppercase()
                    .replace(|c: char| c.is_ascii_digit(), "A")
                    .into()
            },
            "hex",
        ),
        ("w1000", |v| v["width"] = 1000.into(), "width"),
        ("packet", |v| v["packet"] = "bogus".into(), "packet"),
        ("seq", |v| v["seq"] = 7.into(), "seq"),
    ];
    for (name, f, needle) in edits {
        let d = copy(name);
        edit_json_line(&d, "rc_to_pg.jsonl", 1, f);
        err(&d, &["rc_to_pg.jsonl:2", needle]);
    }
    // Every seq 0.
    let d = copy("seq0");
    let t = read_text(&d, "ctrl_to_rc.jsonl");
    let z: Vec<String> = t
        .lines()
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            v["seq"] = 0.into();
            v.to_string()
        })
        .collect();
    std::fs::write(d.join("ctrl_to_rc.jsonl"), z.join("\n") + "\n").unwrap();
    err(&d, &["ctrl_to_rc.jsonl:2", "seq"]);
}

#[test]
fn a_corrupted_map_body_fails_its_checksum() {
    let d = copy("mapbody");
    let mut img = std::fs::read(d.join("global.pmkd")).unwrap();
    let k = img.len() / 2;
    img[k] ^= 0x10;
    std::fs::write(d.join("global.pmkd"), &img).unwrap();
    err(&d, &["global.pmkd", "checksum"]);
}

// Finding 6: a bad image (with a matching checksum) names its file.
#[test]
fn a_bad_map_image_names_its_file() {
    let d = copy("maphdr");
    let mut img = std::fs::read(d.join("global.pmkd")).unwrap();
    img[0] ^= 0xff;
    std::fs::write(d.join("global.pmkd"), &img).unwrap();
    let sum = format!("{:016x}", fnv1a64(&img));
    edit_manifest(&d, |v| v["maps"][0]["fnv1a64"] = sum.into());
    err(&d, &["global.pmkd", "photon-map image"]);
}

#[test]
fn an_overlong_line_is_refused_without_reading_it_whole() {
    let d = copy("long");
    let mut t = read_text(&d, "rc_to_pg.jsonl");
    t.push_str(&"x".repeat(1 << 20));
    std::fs::write(d.join("rc_to_pg.jsonl"), t).unwrap();
    let e = err(&d, &["rc_to_pg.jsonl", "longer than"]);
    assert!(
        e.len() < 300,
        "the error quotes the line: {} bytes",
        e.len()
    );
}

#[test]
fn bounded_lines_numbers_lines_and_stops_at_the_limit() {
    let p = Path::new("x.txt");
    let got: Vec<_> = streams::bounded_lines(&b"ab\r\ncd\n\nef"[..], p, 4)
        .map(|r| r.unwrap())
        .collect();
    assert_eq!(
        got,
        [
            (1, "ab".into()),
            (2, "cd".into()),
            (3, String::new()),
            (4, "ef".into())
        ]
    );
    let r: Vec<_> = streams::bounded_lines(&b"abcd\nabcde\nab\n"[..], p, 4).collect();
    assert_eq!(r.len(), 2);
    assert!(matches!(r[1], Err(StreamsError::Line { line: 2, .. })));
}

fn fuzz_cases(default: u32) -> u32 {
    std::env::var("PM_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

const FILES: [&str; 6] = [
    "rc_to_ctrl.jsonl",
    "ctrl_to_pg.jsonl",
    "ctrl_to_rc.jsonl",
    "rc_to_pg.jsonl",
    "pg_to_ctrl.jsonl",
    "manifest.json",
];

/// One mutation of a file's bytes.
#[derive(Clone, Debug)]
enum Mutation {
    Flip(usize, u8),
    Insert(usize, Vec<u8>),
    Delete(usize, usize),
    Truncate(usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), 1u8..=255).prop_map(|(a, b)| Mutation::Flip(a, b)),
        (
            any::<usize>(),
            proptest::collection::vec(any::<u8>(), 1..24)
        )
            .prop_map(|(a, v)| Mutation::Insert(a, v)),
        (any::<usize>(), 1usize..64).prop_map(|(a, n)| Mutation::Delete(a, n)),
        any::<usize>().prop_map(Mutation::Truncate),
    ]
}

fn apply(bytes: &mut Vec<u8>, m: &Mutation) {
    let n = bytes.len().max(1);
    match m {
        Mutation::Flip(a, x) => {
            if !bytes.is_empty() {
                bytes[a % n] ^= x;
            }
        }
        Mutation::Insert(a, v) => {
            let at = a % (bytes.len() + 1);
            bytes.splice(at..at, v.iter().copied());
        }
        Mutation::Delete(a, k) => {
            let at = a % n;
            let end = (at + k).min(bytes.len());
            if at < end {
                bytes.drain(at..end);
            }
        }
        Mutation::Truncate(a) => bytes.truncate(a % n),
    }
}

proptest! {
    #![proptest_config(common::proptest_config("streams_fuzz_bytes", fuzz_cases(48)))]

    /// Mutated bytes of any stream file or the manifest: the reader returns (a valid
    /// recording or a clean error naming the file), never panics.
    #[test]
    fn mutated_files_give_a_clean_result(
        file in 0..FILES.len(),
        muts in proptest::collection::vec(mutation(), 1..4),
    ) {
        let d = copy("fuzz");
        let path = d.join(FILES[file]);
        let mut b = std::fs::read(&path).unwrap();
        for m in &muts {
            apply(&mut b, m);
        }
        std::fs::write(&path, &b).unwrap();
        let r = streams::read(&d);
        let _ = std::fs::remove_dir_all(&d);
        if let Err(e) = r {
            let s = e.to_string();
            prop_assert!(s.contains(".json"), "{s}");
        }
    }

    /// A mutated JSON value in one field of one line: clean result, never a panic.
    #[test]
    fn mutated_fields_give_a_clean_result(
        file in 0..5usize,
        line in any::<usize>(),
        field in 0..5usize,
        value in prop_oneof![
            any::<i64>().prop_map(serde_json::Value::from),
            any::<u64>().prop_map(serde_json::Value::from),
            any::<f64>().prop_map(|x| serde_json::json!(x)),
            "[0-9a-fA-F]{0,140}".prop_map(serde_json::Value::from),
            ".{0,20}".prop_map(serde_json::Value::from),
            Just(serde_json::Value::Null),
        ],
    ) {
        let d = copy("fuzzf");
        let name = FILES[file];
        let n = read_text(&d, name).lines().count();
        let key = ["tile", "seq", "packet", "width", "hex"][field];
        edit_json_line(&d, name, line % n, |v| v[key] = value.clone());
        let r = streams::read(&d);
        let _ = std::fs::remove_dir_all(&d);
        if let Err(e) = r {
            let s = e.to_string();
            prop_assert!(s.contains(name) || s.contains("pg_to_ctrl"), "{s}");
        }
    }

    /// Arbitrary bytes as a stream file: an error, never a panic.
    #[test]
    fn arbitrary_bytes_are_refused(file in 0..5usize, bytes in proptest::collection::vec(any::<u8>(), 1..2000)) {
        let d = copy("fuzzb");
        std::fs::write(d.join(FILES[file]), &bytes).unwrap();
        let r = streams::read(&d);
        let _ = std::fs::remove_dir_all(&d);
        prop_assert!(r.is_err() || bytes.iter().all(|b| b.is_ascii_whitespace()));
    }
}
