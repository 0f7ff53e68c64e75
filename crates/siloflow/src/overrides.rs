//! Scene overrides by dotted key (`run.dt`, `material.kn`): what `Silo.replace` in Python and
//! the sweeps use to derive one scene from another. The result goes through the same parsing
//! and validation as a scene file, so an unknown key or a value out of range is refused with
//! the field named.

use crate::scene::{SceneError, Silo};

impl Silo {
    /// A copy of this scene with `overrides` (dotted key, value) put in, validated like a scene
    /// file.
    pub fn with_overrides<K: AsRef<str>>(
        &self,
        overrides: impl IntoIterator<Item = (K, toml::Value)>,
    ) -> Result<Silo, SceneError> {
        let mut root = toml::Value::try_from(self).expect("a scene always serialises");
        for (key, value) in overrides {
            let key = key.as_ref();
            let parts: Vec<&str> = key.split('.').collect();
            let mut node = &mut root;
            for (i, part) in parts.iter().enumerate() {
                let table = node.as_table_mut().ok_or_else(|| {
                    SceneError(format!(
                        "invalid key {key}: {} is not a section",
                        parts[..i].join(".")
                    ))
                })?;
                if i + 1 == parts.len() {
                    table.insert((*part).to_string(), value.clone());
                    break;
                }
                node = table
                    .entry((*part).to_string())
                    .or_insert_with(|| toml::Value::Table(Default::default()));
            }
        }
        Silo::from_toml(&toml::to_string(&root).expect("a TOML table always serialises"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> Silo {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/tiny_R04.toml");
        Silo::from_toml(&std::fs::read_to_string(path).unwrap()).unwrap()
    }

    #[test]
    fn overrides_replace_values_and_keep_the_rest() {
        let s = tiny();
        let t = s
            .with_overrides([
                ("run.dt", toml::Value::Float(2e-6)),
                ("run.seed", toml::Value::Integer(7)),
            ])
            .unwrap();
        assert_eq!((t.run.dt, t.run.seed), (2e-6, 7));
        assert_eq!(t.material, s.material);
        assert_eq!(t.outlet.radius, s.outlet.radius);
    }

    #[test]
    fn bad_overrides_are_refused_with_the_key_named() {
        let s = tiny();
        let e = s
            .with_overrides([("run.dt.x", toml::Value::Float(1.0))])
            .unwrap_err()
            .0;
        assert!(
            e.contains("invalid key run.dt.x: run.dt is not a section"),
            "{e}"
        );
        let e = s
            .with_overrides([("run.no_such_field", toml::Value::Float(1.0))])
            .unwrap_err()
            .0;
        assert!(e.contains("no_such_field"), "{e}");
        let e = s
            .with_overrides([("run.dt", toml::Value::Float(-1.0))])
            .unwrap_err()
            .0;
        assert!(e.contains("run.dt"), "{e}");
    }
}
