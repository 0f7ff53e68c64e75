//! # siloflow
//!
//! The silo-discharge study driver: scene files, the run (fill, discharge with re-insertion,
//! outlet sampling), Arrow tables and Parquet/JSON files.

pub mod files;
pub mod tables;
