//! `genu report RESULTS_DIR`: rebuilds report.html from the files an earlier
//! run left, without recomputing. The reference table is the one the main
//! job copied into the results folder and named in run.toml, so the report
//! is the same from any folder.

use std::path::{Path, PathBuf};

use crate::main_job::{EVALUATION_FILE, RUN_FILE};
use crate::results::is_marked_incomplete;
use crate::{PipelineError, Result, ResultExt};

#[derive(serde::Deserialize)]
struct RunFile {
    run: Option<RunSection>,
}

#[derive(serde::Deserialize)]
struct RunSection {
    reference: Option<String>,
}

/// The reference table a results folder's run.toml names, relative to the
/// folder; None when it names none (or there is no run.toml).
pub fn recorded_reference(results: &Path) -> Result<Option<PathBuf>> {
    let file = results.join(RUN_FILE);
    let Ok(text) = std::fs::read_to_string(&file) else {
        return Ok(None);
    };
    let run: RunFile = toml::from_str(&text).step(|| format!("reading {}", file.display()))?;
    Ok(run.run.and_then(|r| r.reference).map(|r| results.join(r)))
}

/// Rebuilds `results/report.html`, with `reference` if given, else the
/// reference run.toml names; a named reference that is missing is an
/// error (the report would lose its reference points). Returns the report.
pub fn rebuild(results: &Path, reference: Option<&Path>) -> Result<PathBuf> {
    if !results.is_dir() {
        return Err(PipelineError::Input(format!(
            "no results folder {}",
            results.display()
        )));
    }
    if is_marked_incomplete(results) {
        return Err(PipelineError::Input(format!(
            "{} is marked incomplete (a run was stopped before it finished); run it again",
            results.display()
        )));
    }
    let reference = match reference {
        Some(r) => Some(r.to_path_buf()),
        None => recorded_reference(results)?,
    };
    if reference.is_none() && results.join(EVALUATION_FILE).is_file() {
        // Results evaluated against a reference that they do not name
        // (written before run.toml named it): a report without it would
        // lose its reference points.
        return Err(PipelineError::Input(format!(
            "{} has an evaluation but names no reference table (give --reference FILE)",
            results.display()
        )));
    }
    if let Some(r) = reference.as_ref().filter(|r| !r.is_file()) {
        return Err(PipelineError::Input(format!(
            "reference table {} not found (give --reference FILE)",
            r.display()
        )));
    }
    genu_report::write_report(results, reference.as_deref())
        .step(|| format!("building the report from {}", results.display()))
}
