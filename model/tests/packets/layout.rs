//! Layout facts against the chapter's stated sizes (seed Tables 7.2-7.6): field tiling, widths
//! and byte counts of every packet (`pm_model::packet::layout`).

use crate::harness::HW;
use crate::oracle::{leaf, leaves, Kind};
use pm_model::catalog;
use pm_model::controller::packets::GatherRequest;
use pm_model::packet::{Family, FieldLayout, PacketLayout};
use pm_model::params::S_B;
use pm_model::ray_caster::packets::eye_record_stated_bytes;

fn check_tiling(name: &str, fields: &[FieldLayout], start: usize, end: usize) {
    let mut at = start;
    for f in fields {
        assert_eq!(
            f.offset, at,
            "{name}: `{}` does not follow its predecessor",
            f.name
        );
        assert!(f.width > 0, "{name}: `{}` is empty", f.name);
        if !f.fields.is_empty() {
            check_tiling(
                &format!("{name}.{}", f.name),
                &f.fields,
                f.offset,
                f.offset + f.width,
            );
        }
        at += f.width;
    }
    assert_eq!(at, end, "{name}: fields do not cover {start}..{end}");
}

fn width(l: &PacketLayout, name: &str) -> usize {
    l.field(name)
        .unwrap_or_else(|| panic!("{}: no field `{name}`", l.name))
        .width
}

/// Bytes of the top-level fields the chapter lists in bytes (all but tag and type).
fn byte_fields(l: &PacketLayout) -> usize {
    l.fields
        .iter()
        .filter(|f| f.name != "tag" && f.name != "type")
        .map(|f| {
            assert_eq!(
                f.width % 8,
                0,
                "{}: `{}` is not whole bytes",
                l.name,
                f.name
            );
            f.width / 8
        })
        .sum()
}

#[test]
fn layouts_match_the_chapter() {
    assert_eq!(S_B, 10);
    assert_eq!(HW.c_j(), 32);
    let all = catalog::packets(&HW);
    let names: Vec<(&str, &str)> = all.iter().map(|l| (l.name, l.table)).collect();
    assert_eq!(
        names,
        [
            ("rc_eye_result", "7.2"),
            ("rc_fg_hit", "7.3"),
            ("ctrl_pg_caustic", "7.4"),
            ("ctrl_pg_is_ravg", "7.4"),
            ("ctrl_fg_ray", "7.5"),
            ("pg_res_fg", "7.6"),
            ("pg_res_caustic", "7.6"),
            ("pg_res_is_ravg", "7.6"),
        ]
    );
    let get = |n: &str| {
        let l = catalog::find(&HW, n).unwrap_or_else(|| panic!("no packet {n}"));
        assert_eq!(Some(&l), all.iter().find(|x| x.name == n));
        l
    };
    assert_eq!(catalog::find(&HW, "pg_res"), None);

    for l in &all {
        assert_eq!(l.bytes, l.bits.div_ceil(8), "{}", l.name);
        check_tiling(l.name, &l.fields, 0, l.bits);
        // The library's own leaf list agrees with the walk here.
        let mine: Vec<(String, usize, usize, bool)> = leaves(l)
            .into_iter()
            .map(|f| (f.path, f.offset, f.width, f.kind == Kind::Fp16NonNeg))
            .collect();
        let theirs: Vec<(String, usize, usize, bool)> = l
            .leaves()
            .into_iter()
            .map(|f| (f.path, f.offset, f.width, f.fp16))
            .collect();
        assert_eq!(mine, theirs, "{}", l.name);
        // Common fields.
        let tag = l.field("tag").unwrap();
        assert_eq!((tag.offset, tag.width), (0, 1), "{}", l.name);
        let ofs = l.field("xo_yo").unwrap();
        assert_eq!(ofs.width, 8, "{}", l.name);
        let xo = leaf(l, "xo_yo.xo");
        let yo = leaf(l, "xo_yo.yo");
        assert_eq!((xo.offset, xo.width), (ofs.offset, 4), "{}", l.name);
        assert_eq!((yo.offset, yo.width), (ofs.offset + 4, 4), "{}", l.name);
        for g in ["x", "y"] {
            if let Some(f) = l.field(g) {
                assert_eq!(f.width, 48, "{}.{g}", l.name);
                assert_eq!(
                    f.fields.iter().map(|c| c.width).collect::<Vec<_>>(),
                    [16, 16, 16]
                );
            }
        }
        for g in ["n", "omega_o", "omega_i"] {
            if let Some(f) = l.field(g) {
                assert_eq!(f.width, 32, "{}.{g}", l.name);
            }
        }
        for g in ["w_acc", "l_direct", "fp_part", "e_part"] {
            if let Some(f) = l.field(g) {
                assert_eq!(f.width, 48, "{}.{g}", l.name);
                let rgb: Vec<(&str, usize)> = f
                    .fields
                    .iter()
                    .map(|c| (c.name.as_str(), c.width))
                    .collect();
                assert_eq!(rgb, [("r", 16), ("g", 16), ("b", 16)], "{}.{g}", l.name);
            }
        }
        for g in ["w_ic", "r_avg"] {
            if let Some(f) = l.field(g) {
                assert_eq!(f.width, 16, "{}.{g}", l.name);
            }
        }
        if let Some(f) = l.field("f_p") {
            assert_eq!(f.width, 8 * S_B, "{}.f_p", l.name);
            assert_eq!(leaf(l, "f_p.n.theta").width, 16);
        }
    }

    // Table 7.2 and its central-table record.
    let eye = get("rc_eye_result");
    assert_eq!(eye.stated_bytes, None);
    assert_eq!(eye_record_stated_bytes(), 21 + S_B);
    let record_bits =
        eye.bits - width(&eye, "tag") - width(&eye, "xo_yo") - width(&eye, "l_direct");
    assert_eq!(record_bits / 8, eye_record_stated_bytes());
    assert_eq!(width(&eye, "flags"), 8);
    assert_eq!(width(&eye, "n"), 32);
    assert_eq!(width(&eye, "omega_o"), 32);

    // Table 7.3 (reconstructed): no stated size.
    let hit = get("rc_fg_hit");
    assert_eq!(hit.stated_bytes, None);
    assert_eq!(width(&hit, "y"), 48);

    // Table 7.4.
    let c = get("ctrl_pg_caustic");
    assert_eq!((c.bits, c.bytes, c.stated_bytes), (218, 28, Some(18 + S_B)));
    assert_eq!(18 + S_B, 28);
    let i = get("ctrl_pg_is_ravg");
    assert_eq!((i.bits, i.bytes, i.stated_bytes), (90, 12, Some(12)));
    for l in [&c, &i] {
        let t = l.field("type").unwrap();
        assert_eq!((t.offset, t.width), (1, 1), "{}", l.name);
        assert_eq!(t.offset, GatherRequest::TYPE_OFFSET);
        assert_eq!(t.width as u32, GatherRequest::TYPE_WIDTH);
        // The listed byte fields plus one byte for tag and type give the stated size.
        assert_eq!(byte_fields(l) + 1, l.stated_bytes.unwrap(), "{}", l.name);
        assert_eq!(l.bytes, l.stated_bytes.unwrap(), "{}", l.name);
    }
    assert_eq!(c.field("type").unwrap().value, Some(0));
    assert_eq!(i.field("type").unwrap().value, Some(1));
    assert_eq!(width(&c, "omega_o"), 32);
    assert_eq!(width(&i, "n"), 32);
    assert_eq!(c.field("w_acc").map(|f| f.width), Some(48));
    assert!(i.field("w_acc").is_none() && i.field("f_p").is_none());

    // Table 7.5.
    let r = get("ctrl_fg_ray");
    assert_eq!((r.bits, r.bytes, r.stated_bytes), (153, 20, Some(20)));
    assert!(r.field("type").is_none());
    assert_eq!(byte_fields(&r) + 1, 20);
    assert_eq!(width(&r, "omega_i"), 32);
    assert_eq!(width(&r, "w_ic"), 16);

    // Table 7.6: the listed byte fields come to exactly 3 bytes under each stated total.
    let fg = get("pg_res_fg");
    let cr = get("pg_res_caustic");
    let ir = get("pg_res_is_ravg");
    assert_eq!((fg.bits, fg.bytes, fg.stated_bytes), (107, 14, Some(16)));
    assert_eq!((cr.bits, cr.bytes, cr.stated_bytes), (59, 8, Some(10)));
    assert_eq!(
        (ir.bits, ir.bytes, ir.stated_bytes),
        (539, 68, Some(6 + 2 * 32))
    );
    for (code, l) in [&fg, &cr, &ir].into_iter().enumerate() {
        let t = l.field("type").unwrap();
        assert_eq!(
            (t.offset, t.width, t.value),
            (1, 2, Some(code as u64)),
            "{}",
            l.name
        );
        assert_eq!(byte_fields(l) + 3, l.stated_bytes.unwrap(), "{}", l.name);
    }
    assert_eq!(width(&fg, "fp_part"), 48);
    assert_eq!(width(&fg, "e_part"), 48);
    assert!(cr.field("e_part").is_none() && cr.field("r_avg").is_none());
    assert_eq!(width(&ir, "r_avg"), 16);
    let p_li = ir.field("p_li").unwrap();
    assert_eq!(p_li.width, 16 * HW.c_j());
    assert_eq!(p_li.fields.len(), HW.c_j());
    assert!(p_li
        .fields
        .iter()
        .all(|c| c.width == 16 && c.sv_type == "fp16_t"));
    assert_eq!(leaf(&ir, "p_li[0]").offset, p_li.offset);
    assert_eq!(leaf(&ir, "p_li[31]").offset, p_li.offset + 31 * 16);

    // The buses.
    let buses = catalog::buses(&HW);
    let req = buses.iter().find(|b| b.name == "pg_req").unwrap();
    assert_eq!((req.bits, req.type_offset, req.type_width), (218, 1, 1));
    assert_eq!(
        req.variants,
        [
            (0, "caustic", "ctrl_pg_caustic"),
            (1, "is_ravg", "ctrl_pg_is_ravg")
        ]
    );
    let res = buses.iter().find(|b| b.name == "pg_res").unwrap();
    assert_eq!((res.bits, res.type_offset, res.type_width), (539, 1, 2));
    assert_eq!(
        res.variants,
        [
            (0, "fg", "pg_res_fg"),
            (1, "caustic", "pg_res_caustic"),
            (2, "is_ravg", "pg_res_is_ravg")
        ]
    );
}
