//! docs/configuration.md lists every key's range exactly as the code checks it.

use mmrl::config::Experiment;

/// The ranges table, one row per key, as docs/configuration.md must hold it.
fn ranges_table() -> String {
    let mut rows = vec!["| key | range |".to_string(), "|---|---|".to_string()];
    for (section, ranges) in Experiment::ranges() {
        for r in ranges {
            rows.push(format!("| `{section}.{}` | {} |", r.key, r.interval()));
        }
    }
    rows.join("\n")
}

#[test]
fn configuration_doc_lists_every_range() {
    let doc = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/docs/configuration.md"
    ))
    .unwrap();
    let table = ranges_table();
    assert!(
        doc.contains(&table),
        "docs/configuration.md must hold this ranges table:\n\n{table}\n"
    );
}
