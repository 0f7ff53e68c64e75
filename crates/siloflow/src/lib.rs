//! # siloflow
//!
//! The silo-discharge study driver: scene files, the run (fill, discharge with re-insertion,
//! outlet sampling), Arrow tables and Parquet/JSON files.

pub mod cli;
pub mod demo;
pub mod files;
pub mod guard;
pub mod lammps;
pub mod memory;
mod overrides;
pub mod provenance;
pub mod rng;
pub mod run;
pub mod scene;
pub mod summary;
pub mod tables;
