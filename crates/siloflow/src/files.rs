//! Output files that are never half-written.
//!
//! Every writer here follows the same discipline: the content goes to a uniquely named temporary
//! file in the *same directory* as the target (`.<file name>.<random>.tmp`, made by the `tempfile`
//! crate); the temporary file is flushed and `sync_all`ed, then renamed onto the final name. On
//! POSIX the rename is atomic, so a reader (or a `--resume` after a crash) sees either the previous
//! complete file or the new complete file under the final name — never a truncated one. On any
//! failure the temporary file is removed and the error, naming the path and the operation, is
//! returned; nothing here panics on an I/O error. After the rename the directory itself is synced
//! where the platform allows it (best effort), so the new name survives a power loss too.
//!
//! Parquet files use Snappy compression and embed the Arrow schema, so field metadata (the
//! `"unit"` of every column, see [`crate::tables`]) survives a round trip through
//! [`read_parquet`].

use std::fs::File;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use arrow::datatypes::SchemaRef;
use arrow::error::ArrowError;
use arrow::record_batch::RecordBatch;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::errors::ParquetError;
use parquet::file::properties::WriterProperties;

/// The operation that failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileOp {
    /// Writing (creating, encoding, syncing or renaming onto) the file.
    Write,
    /// Opening or decoding the file.
    Read,
}

impl FileOp {
    fn verb(self) -> &'static str {
        match self {
            FileOp::Write => "write",
            FileOp::Read => "read",
        }
    }
}

/// The underlying cause of a [`FileError`].
#[derive(Debug, thiserror::Error)]
pub enum FileErrorKind {
    /// An I/O error.
    #[error(transparent)]
    Io(#[from] io::Error),
    /// A Parquet encoding or decoding error.
    #[error(transparent)]
    Parquet(#[from] ParquetError),
    /// An Arrow error (decoding record batches).
    #[error(transparent)]
    Arrow(#[from] ArrowError),
    /// A JSON serialisation error.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// The input cannot be written as asked (e.g. a path without a file name, or a batch whose
    /// schema differs from the file's).
    #[error("{0}")]
    Invalid(String),
}

/// A failed file operation: which file, which operation, which step, and why.
///
/// Displays as `cannot write out/crossings.parquet: <step>: <cause>`.
#[derive(Debug, thiserror::Error)]
#[error("cannot {} {}: {}{kind}", op.verb(), path.display(), step.as_ref().map(|s| format!("{s}: ")).unwrap_or_default())]
pub struct FileError {
    path: PathBuf,
    op: FileOp,
    step: Option<String>,
    #[source]
    kind: FileErrorKind,
}

impl FileError {
    fn new(path: &Path, op: FileOp, step: Option<String>, kind: FileErrorKind) -> Self {
        Self {
            path: path.to_path_buf(),
            op,
            step,
            kind,
        }
    }

    /// The final path the operation was about (not the temporary file).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The operation that failed.
    pub fn op(&self) -> FileOp {
        self.op
    }

    /// The underlying cause.
    pub fn kind(&self) -> &FileErrorKind {
        &self.kind
    }
}

/// Writes `path` atomically: `fill` writes the content into a temporary file next to it, which is
/// then synced and renamed onto `path` (removed instead on any failure).
fn write_atomic_with<F>(path: &Path, fill: F) -> Result<(), FileError>
where
    F: FnOnce(&mut File) -> Result<(), FileErrorKind>,
{
    let err =
        |step: String, kind: FileErrorKind| FileError::new(path, FileOp::Write, Some(step), kind);
    let name = path.file_name().ok_or_else(|| {
        FileError::new(
            path,
            FileOp::Write,
            None,
            FileErrorKind::Invalid("the path has no file name".into()),
        )
    })?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let mut prefix = std::ffi::OsString::from(".");
    prefix.push(name);
    prefix.push(".");
    let mut builder = tempfile::Builder::new();
    builder.prefix(&prefix).suffix(".tmp");
    // Output files are ordinary files (rw-r--r-- less the umask), not the 0600 of a private
    // temporary file.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o644));
    }
    let mut tmp = builder
        .tempfile_in(dir)
        .map_err(|e| err("creating a temporary file".into(), e.into()))?;
    let shown = tmp.path().display().to_string();
    fill(tmp.as_file_mut()).map_err(|k| err(format!("writing temporary file {shown}"), k))?;
    let file = tmp.as_file_mut();
    file.flush()
        .and_then(|()| file.sync_all())
        .map_err(|e| err(format!("syncing temporary file {shown}"), e.into()))?;
    tmp.persist(path)
        .map_err(|e| err(format!("renaming {shown} onto it"), e.error.into()))?;
    sync_parent_dir(path);
    Ok(())
}

/// Best-effort sync of the directory holding `path`, so the rename itself is durable.
fn sync_parent_dir(path: &Path) {
    #[cfg(unix)]
    {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        if let Ok(d) = File::open(dir) {
            let _ = d.sync_all();
        }
    }
    #[cfg(not(unix))]
    let _ = path;
}

/// Writes `bytes` to `path` atomically (temporary file, `sync_all`, rename). Used for checkpoints.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<(), FileError> {
    write_atomic_with(path, |f| f.write_all(bytes).map_err(FileErrorKind::Io))
}

/// Writes `value` to `path` as pretty-printed JSON with a trailing newline, atomically.
pub fn write_json(path: &Path, value: &serde_json::Value) -> Result<(), FileError> {
    let mut bytes = serde_json::to_vec_pretty(value).map_err(|e| {
        FileError::new(
            path,
            FileOp::Write,
            Some("encoding JSON".into()),
            FileErrorKind::Json(e),
        )
    })?;
    bytes.push(b'\n');
    write_bytes_atomic(path, &bytes)
}

fn writer_properties() -> WriterProperties {
    WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .build()
}

/// Writes one record batch to `path` as a Snappy-compressed Parquet file, atomically.
pub fn write_parquet(path: &Path, batch: &RecordBatch) -> Result<(), FileError> {
    write_parquet_batches(path, batch.schema(), std::slice::from_ref(batch))
}

/// Writes `batches` (each with exactly `schema`, field metadata included) to `path` as one
/// Snappy-compressed Parquet file, atomically. With no batches the file holds the schema and zero
/// rows.
pub fn write_parquet_batches(
    path: &Path,
    schema: SchemaRef,
    batches: &[RecordBatch],
) -> Result<(), FileError> {
    if let Some(k) = batches
        .iter()
        .position(|b| b.schema_ref().fields() != schema.fields())
    {
        return Err(FileError::new(
            path,
            FileOp::Write,
            None,
            FileErrorKind::Invalid(format!(
                "record batch {k} has a schema different from the file's"
            )),
        ));
    }
    write_atomic_with(path, |file| {
        let mut writer = ArrowWriter::try_new(file, schema, Some(writer_properties()))?;
        for b in batches {
            writer.write(b)?;
        }
        writer.close()?;
        Ok(())
    })
}

/// Reads a Parquet file written by [`write_parquet`] / [`write_parquet_batches`]: its Arrow schema
/// (with field metadata) and all its record batches.
pub fn read_parquet_with_schema(path: &Path) -> Result<(SchemaRef, Vec<RecordBatch>), FileError> {
    let err = |step: &str, kind: FileErrorKind| {
        FileError::new(path, FileOp::Read, Some(step.to_string()), kind)
    };
    let file = File::open(path).map_err(|e| err("opening", e.into()))?;
    let builder = ParquetRecordBatchReaderBuilder::try_new(file)
        .map_err(|e| err("reading metadata", e.into()))?;
    let schema = builder.schema().clone();
    let reader = builder.build().map_err(|e| err("decoding", e.into()))?;
    let batches = reader
        .collect::<Result<Vec<RecordBatch>, ArrowError>>()
        .map_err(|e| err("decoding", e.into()))?;
    Ok((schema, batches))
}

/// Reads all record batches of a Parquet file (see [`read_parquet_with_schema`] to get the schema
/// of a file with zero rows too).
pub fn read_parquet(path: &Path) -> Result<Vec<RecordBatch>, FileError> {
    read_parquet_with_schema(path).map(|(_, b)| b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tables::{self, tests as t};
    use arrow::compute::concat_batches;
    use std::fs;

    /// A fresh, uniquely named directory, removed on drop.
    struct TempDir(tempfile::TempDir);

    impl TempDir {
        fn new(tag: &str) -> Self {
            TempDir(
                tempfile::Builder::new()
                    .prefix(&format!("siloflow-files-{tag}-"))
                    .tempdir()
                    .unwrap(),
            )
        }
        fn path(&self) -> &Path {
            self.0.path()
        }
        fn entries(&self) -> Vec<String> {
            let mut v: Vec<String> = fs::read_dir(self.path())
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            v.sort();
            v
        }
    }

    /// Compares batches value by value, treating NaN as equal to NaN (RecordBatch's PartialEq
    /// compares floats with `==` semantics on the raw data, which we avoid relying on).
    fn assert_same(a: &RecordBatch, b: &RecordBatch) {
        assert_eq!(a.schema(), b.schema());
        assert_eq!(a.num_rows(), b.num_rows());
        for (ca, cb) in a.columns().iter().zip(b.columns()) {
            let (da, db) = (ca.to_data(), cb.to_data());
            assert_eq!(da.data_type(), db.data_type());
            assert_eq!(da.len(), db.len());
            assert_eq!(da.null_count(), db.null_count());
            // Primitive columns: compare the value bytes (bit-exact, NaN-safe).
            let width = da.data_type().primitive_width().unwrap();
            let bytes = |d: &arrow::array::ArrayData| {
                d.buffers()[0].as_slice()[d.offset() * width..(d.offset() + d.len()) * width]
                    .to_vec()
            };
            assert_eq!(bytes(&da), bytes(&db));
        }
    }

    fn round_trip(dir: &TempDir, name: &str, batch: &RecordBatch) {
        let path = dir.path().join(name);
        write_parquet(&path, batch).unwrap();
        let (schema, back) = read_parquet_with_schema(&path).unwrap();
        assert_eq!(schema, batch.schema(), "{name}: schema");
        for f in schema.fields() {
            assert!(
                f.metadata().get(tables::UNIT_KEY).is_some(),
                "{name}.{}: unit lost",
                f.name()
            );
        }
        let back = concat_batches(&schema, &back).unwrap();
        assert_same(&back, batch);
    }

    #[test]
    fn every_table_round_trips() {
        let dir = TempDir::new("roundtrip");
        let p = t::ParticleData::new();
        let c = t::ContactData::new();
        let batches = [
            (
                "crossings.parquet",
                tables::crossings_batch(&t::sample_crossings()).unwrap(),
            ),
            (
                "packing.parquet",
                tables::packing_batch(&t::sample_snapshots()).unwrap(),
            ),
            (
                "flow.parquet",
                tables::flow_batch(&t::sample_flow()).unwrap(),
            ),
            (
                "profiles.parquet",
                tables::profiles_batch(&t::sample_profiles()).unwrap(),
            ),
            (
                "particles.parquet",
                tables::particles_batch(&p.columns(false)).unwrap(),
            ),
            (
                "particles_q.parquet",
                tables::particles_batch(&p.columns(true)).unwrap(),
            ),
            (
                "contacts.parquet",
                tables::contacts_batch(&c.columns()).unwrap(),
            ),
        ];
        for (name, batch) in &batches {
            round_trip(&dir, name, batch);
        }
        // NaN φ survives.
        let back = read_parquet(&dir.path().join("packing.parquet")).unwrap();
        let phi = back[0]
            .column_by_name("phi")
            .unwrap()
            .as_any()
            .downcast_ref::<arrow::array::Float64Array>()
            .unwrap()
            .value(1);
        assert!(phi.is_nan());
        // Only the final files remain: no temporary files.
        let mut expected: Vec<String> = batches.iter().map(|(n, _)| n.to_string()).collect();
        expected.sort();
        assert_eq!(dir.entries(), expected);
    }

    #[test]
    fn parquet_is_snappy_compressed() {
        let dir = TempDir::new("snappy");
        let path = dir.path().join("crossings.parquet");
        write_parquet(
            &path,
            &tables::crossings_batch(&t::sample_crossings()).unwrap(),
        )
        .unwrap();
        let builder = ParquetRecordBatchReaderBuilder::try_new(File::open(&path).unwrap()).unwrap();
        let meta = builder.metadata();
        assert_eq!(meta.num_row_groups(), 1);
        let rg = meta.row_group(0);
        assert_eq!(rg.num_columns(), 9);
        for c in rg.columns() {
            assert_eq!(c.compression(), Compression::SNAPPY);
        }
    }

    #[test]
    fn several_batches_and_empty_file() {
        let dir = TempDir::new("batches");
        let path = dir.path().join("flow.parquet");
        let a = tables::flow_batch(&t::sample_flow()).unwrap();
        let b = tables::flow_batch(&t::sample_flow()[..1]).unwrap();
        write_parquet_batches(&path, tables::flow_schema(), &[a.clone(), b.clone()]).unwrap();
        let back = read_parquet(&path).unwrap();
        let back = concat_batches(&tables::flow_schema(), &back).unwrap();
        assert_same(
            &back,
            &concat_batches(&tables::flow_schema(), &[a, b]).unwrap(),
        );

        // Zero batches: a valid file with the schema and no rows (overwriting the previous one).
        write_parquet_batches(&path, tables::flow_schema(), &[]).unwrap();
        let (schema, back) = read_parquet_with_schema(&path).unwrap();
        assert_eq!(schema, tables::flow_schema());
        assert_eq!(back.iter().map(RecordBatch::num_rows).sum::<usize>(), 0);
        assert_eq!(dir.entries(), vec!["flow.parquet".to_string()]);
    }

    #[test]
    fn failed_write_leaves_no_file() {
        let dir = TempDir::new("fail");
        let missing = dir.path().join("no-such-dir");
        let path = missing.join("crossings.parquet");
        let batch = tables::crossings_batch(&t::sample_crossings()).unwrap();
        let e = write_parquet(&path, &batch).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.starts_with(&format!("cannot write {}: ", path.display())),
            "{msg}"
        );
        assert_eq!(e.op(), FileOp::Write);
        assert_eq!(e.path(), path.as_path());
        assert!(matches!(e.kind(), FileErrorKind::Io(_)));
        assert!(std::error::Error::source(&e).is_some());
        assert!(!path.exists());
        assert!(!missing.exists());

        let e = write_json(&path, &serde_json::json!({"a": 1})).unwrap_err();
        assert!(e.to_string().contains("cannot write"), "{e}");
        let e = write_bytes_atomic(&path, b"x").unwrap_err();
        assert!(e.to_string().contains("crossings.parquet"), "{e}");
        assert!(!path.exists());
        assert!(dir.entries().is_empty());
    }

    #[test]
    fn failed_encoding_keeps_previous_file() {
        let dir = TempDir::new("keep");
        let path = dir.path().join("flow.parquet");
        let good = tables::flow_batch(&t::sample_flow()).unwrap();
        write_parquet(&path, &good).unwrap();
        let before = fs::read(&path).unwrap();
        // A batch of another table under the flow schema is refused; the old file is intact.
        let other = tables::crossings_batch(&t::sample_crossings()).unwrap();
        let e = write_parquet_batches(&path, tables::flow_schema(), &[good, other]).unwrap_err();
        assert!(e.to_string().contains("record batch 1"), "{e}");
        assert_eq!(fs::read(&path).unwrap(), before);
        assert_eq!(dir.entries(), vec!["flow.parquet".to_string()]);
    }

    #[test]
    fn fill_error_removes_temporary() {
        let dir = TempDir::new("fill");
        let path = dir.path().join("ckpt.bin");
        let e = write_atomic_with(&path, |f| {
            f.write_all(b"partial")?;
            Err(FileErrorKind::Invalid("simulated failure".into()))
        })
        .unwrap_err();
        assert!(e.to_string().contains("simulated failure"), "{e}");
        assert!(e.to_string().contains("/.ckpt.bin."), "{e}");
        assert!(dir.entries().is_empty());
    }

    #[test]
    fn read_errors_name_the_path() {
        let dir = TempDir::new("read");
        let path = dir.path().join("absent.parquet");
        let e = read_parquet(&path).unwrap_err();
        assert_eq!(e.op(), FileOp::Read);
        assert!(
            e.to_string()
                .starts_with(&format!("cannot read {}: ", path.display())),
            "{e}"
        );

        let junk = dir.path().join("junk.parquet");
        write_bytes_atomic(&junk, b"this is not parquet").unwrap();
        let e = read_parquet(&junk).unwrap_err();
        assert!(matches!(e.kind(), FileErrorKind::Parquet(_)), "{e}");
        assert!(e.to_string().contains("junk.parquet"), "{e}");
    }

    #[cfg(unix)]
    #[test]
    fn written_files_are_readable_by_others() {
        use std::os::unix::fs::PermissionsExt;
        let dir = TempDir::new("mode");
        let path = dir.path().join("run.json");
        write_json(&path, &serde_json::json!({"a": 1})).unwrap();
        let mode = fs::metadata(&path).unwrap().permissions().mode() & 0o777;
        // A plain file made the usual way shows this process's umask (0666 less it).
        let plain = dir.path().join("plain");
        File::create(&plain).unwrap();
        let umasked = fs::metadata(&plain).unwrap().permissions().mode() & 0o777;
        assert_eq!(
            mode,
            umasked & 0o644,
            "{mode:o} (a plain file: {umasked:o})"
        );
    }

    #[test]
    fn json_and_bytes() {
        let dir = TempDir::new("json");
        let path = dir.path().join("run.json");
        let v = serde_json::json!({"seed": 7, "w": {"value": 0.0125, "se": 0.0001}});
        write_json(&path, &v).unwrap();
        let text = fs::read_to_string(&path).unwrap();
        assert!(text.contains("\n  \"seed\": 7"), "{text}");
        assert!(text.ends_with("}\n"));
        let back: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(back, v);

        let ckpt = dir.path().join("state.ckpt");
        write_bytes_atomic(&ckpt, &[1, 2, 3]).unwrap();
        write_bytes_atomic(&ckpt, &[4, 5]).unwrap();
        assert_eq!(fs::read(&ckpt).unwrap(), vec![4, 5]);
        assert_eq!(
            dir.entries(),
            vec!["run.json".to_string(), "state.ckpt".to_string()]
        );
        assert!(write_bytes_atomic(Path::new("/"), b"x").is_err());
    }
}
