//! Prints the output tables' schemas as Markdown (used for the README):
//! `cargo run --release -p siloflow --example schemas`.

fn main() {
    for (name, schema) in siloflow::tables::all_schemas() {
        println!("#### `{name}.parquet`\n");
        println!("{}", siloflow::tables::schema_markdown(&schema));
    }
}
