//! Atomic file writing (placeholder).
