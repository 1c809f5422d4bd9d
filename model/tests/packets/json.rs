//! The JSON form of the packet catalogue (`pm_model::catalog`, `pmsim packets --json`) against
//! the layouts.

use crate::harness::HW;
use pm_model::catalog;
use pm_model::packet::FieldLayout;

fn check_json_fields(ctx: &str, fields: &serde_json::Value, layout: &[FieldLayout]) {
    let arr = fields
        .as_array()
        .unwrap_or_else(|| panic!("{ctx}: `fields` is not a list"));
    assert_eq!(arr.len(), layout.len(), "{ctx}");
    assert!(!arr.is_empty(), "{ctx}: no fields");
    for (j, f) in arr.iter().zip(layout) {
        let name = j["name"]
            .as_str()
            .unwrap_or_else(|| panic!("{ctx}: field without name: {j}"));
        assert_eq!(name, f.name, "{ctx}");
        assert_eq!(j["offset"].as_u64(), Some(f.offset as u64), "{ctx}.{name}");
        assert_eq!(j["width"].as_u64(), Some(f.width as u64), "{ctx}.{name}");
        match j.get("fields") {
            Some(sub) => check_json_fields(&format!("{ctx}.{name}"), sub, &f.fields),
            None => assert!(f.fields.is_empty(), "{ctx}.{name}: sub-fields missing"),
        }
    }
}

#[test]
fn json_catalogue() {
    let all = catalog::packets(&HW);
    let v = serde_json::to_value(&all).unwrap();
    let list = v.as_array().expect("a list");
    assert_eq!(list.len(), 8);
    for (j, l) in list.iter().zip(&all) {
        assert!(j.is_object(), "{j}");
        assert_eq!(j["name"].as_str(), Some(l.name));
        assert_eq!(j["bits"].as_u64(), Some(l.bits as u64), "{}", l.name);
        assert_eq!(j["bytes"].as_u64(), Some(l.bytes as u64), "{}", l.name);
        check_json_fields(l.name, &j["fields"], &l.fields);
    }
    let eye = &list[0];
    assert_eq!(eye["bits"], 305);
    assert!(eye.get("stated_bytes").is_none());
    assert_eq!(list[2]["stated_bytes"], 28);
    let ty = list[7]["fields"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["name"] == "type")
        .unwrap();
    assert_eq!(ty["value"], 2);
    // Round-trips through text as `pmsim packets --json` prints it.
    let text = serde_json::to_string_pretty(&all).unwrap();
    let back: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(back, v);

    let buses = serde_json::to_value(catalog::buses(&HW)).unwrap();
    assert_eq!(buses[0]["name"], "pg_req");
    assert_eq!(buses[0]["bits"], 218);
    assert_eq!(buses[1]["name"], "pg_res");
    assert_eq!(buses[1]["bits"], 539);
}
