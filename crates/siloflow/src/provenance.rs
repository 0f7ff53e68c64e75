//! What built this program: the record every `run.json` and `fill.json` carries under `build`,
//! so that a result names the code that made it (see the build script, `build.rs`).

/// The git commit the program was built from ("unknown" outside a git checkout).
pub const COMMIT: &str = env!("SILOFLOW_COMMIT");

/// Whether the Rust code (`crates/`, `Cargo.toml`, `Cargo.lock`) differed from [`COMMIT`] when
/// it was built: "false", "true", or "unknown".
pub const CODE_MODIFIED: &str = env!("SILOFLOW_CODE_MODIFIED");

/// `{"version", "commit", "code_modified"}` (`code_modified` is true, false or null).
pub fn build_json() -> serde_json::Value {
    let modified = match CODE_MODIFIED {
        "false" => serde_json::Value::Bool(false),
        "true" => serde_json::Value::Bool(true),
        _ => serde_json::Value::Null,
    };
    serde_json::json!({
        "version": env!("CARGO_PKG_VERSION"),
        "commit": COMMIT,
        "code_modified": modified,
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_build_record_names_a_commit_or_says_unknown() {
        let b = super::build_json();
        let c = b["commit"].as_str().unwrap();
        assert!(
            c == "unknown" || (c.len() == 40 && c.chars().all(|ch| ch.is_ascii_hexdigit())),
            "{c}"
        );
        assert_eq!(b["version"], env!("CARGO_PKG_VERSION"));
    }
}
