//! Schemas rendered as Markdown tables (the README's table reference).

use arrow::datatypes::{DataType, Schema, SchemaRef};

use super::{
    contacts_schema, crossings_schema, flow_schema, packing_schema,
    particles_schema_with_orientation, profiles_schema, UNIT_KEY,
};

/// Short, pyarrow-style name of an Arrow type (`float64`, `uint32`, …).
fn type_name(data_type: &DataType) -> String {
    match data_type {
        DataType::Float64 => "float64".into(),
        DataType::Float32 => "float32".into(),
        DataType::UInt32 => "uint32".into(),
        DataType::UInt64 => "uint64".into(),
        DataType::Int32 => "int32".into(),
        DataType::Int64 => "int64".into(),
        DataType::Boolean => "bool".into(),
        DataType::Utf8 => "string".into(),
        other => other.to_string(),
    }
}

/// Renders `schema` as a Markdown table with the columns `column | type | unit`, one row per
/// field, for the README. A field without unit metadata shows an empty unit.
pub fn schema_markdown(schema: &Schema) -> String {
    let mut out = String::from("| column | type | unit |\n|---|---|---|\n");
    for f in schema.fields() {
        let unit = f.metadata().get(UNIT_KEY).map(String::as_str).unwrap_or("");
        out.push_str(&format!(
            "| `{}` | {} | {} |\n",
            f.name(),
            type_name(f.data_type()),
            unit
        ));
    }
    out
}

/// All table schemas by table name, e.g. for generating the README (`particles` is shown with its
/// optional orientation columns `qw`…`qz`).
pub fn all_schemas() -> Vec<(&'static str, SchemaRef)> {
    vec![
        ("crossings", crossings_schema()),
        ("packing", packing_schema()),
        ("flow", flow_schema()),
        ("profiles", profiles_schema()),
        ("particles", particles_schema_with_orientation()),
        ("contacts", contacts_schema()),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use arrow::datatypes::Field;

    #[test]
    fn markdown_table() {
        let md = schema_markdown(&flow_schema());
        let lines: Vec<&str> = md.lines().collect();
        assert_eq!(lines[0], "| column | type | unit |");
        assert_eq!(lines[1], "|---|---|---|");
        assert_eq!(lines[2], "| `t_start` | float64 | s |");
        assert_eq!(lines[4], "| `count` | int64 | 1 |");
        assert_eq!(lines[5], "| `w` | float64 | kg/s |");
        assert_eq!(lines.len(), 6);
        let md = schema_markdown(&contacts_schema());
        assert!(md.contains("| `j` | int64 | 1 |"));
        assert!(md.contains("| `i` | uint32 | 1 |"));
        let bare = Schema::new(vec![Field::new("a", DataType::Float64, false)]);
        assert!(schema_markdown(&bare).contains("| `a` | float64 |  |"));
    }
}
