//! `ptc-brake study seed`: the chapter-4 cases of the seed validation file.

use std::path::Path;

/// Runs the study, printing a table and writing CSV and SVG files into `out`.
pub fn run(_cases: Option<&Path>, _out: &Path) -> Result<(), String> {
    Err("study seed is being built".into())
}
