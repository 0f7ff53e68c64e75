//! What built this program: the record every `run.json` and `fill.json` carries under `build`,
//! so that a result names the code that made it (see the build script, `build.rs`).

/// The git commit the program was built from ("unknown" outside a git checkout).
pub const COMMIT: &str = env!("SILOFLOW_COMMIT");

/// Whether the Rust code (`crates/`, `Cargo.toml`, `Cargo.lock`) differed from [`COMMIT`] when
/// it was built: "false", "true", or "unknown".
pub const CODE_MODIFIED: &str = env!("SILOFLOW_CODE_MODIFIED");

/// The record of this build: version, commit, and whether the code differed from it.
pub fn build() -> crate::summary::Build {
    crate::summary::Build {
        version: env!("CARGO_PKG_VERSION").into(),
        commit: COMMIT.into(),
        code_modified: match CODE_MODIFIED {
            "false" => Some(false),
            "true" => Some(true),
            _ => None,
        },
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_build_record_names_a_commit_or_says_unknown() {
        let b = super::build();
        let c = b.commit.as_str();
        assert!(
            c == "unknown" || (c.len() == 40 && c.chars().all(|ch| ch.is_ascii_hexdigit())),
            "{c}"
        );
        assert_eq!(b.version, env!("CARGO_PKG_VERSION"));
    }
}
