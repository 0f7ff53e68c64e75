//! Arrow tables (placeholder).
