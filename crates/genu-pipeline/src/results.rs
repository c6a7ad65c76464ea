//! Atomic results folders. A command writes into `<out>.incomplete`, a
//! sibling of its output folder that holds the marker file
//! [`genu_report::INCOMPLETE_MARKER`] from its first moment; only when every
//! file is written does the folder replace `<out>`: the old folder is moved
//! to `<out>.replaced`, the new one renamed to `<out>`, its marker removed,
//! and the old one marked and deleted. A kill at any moment therefore
//! leaves `<out>` complete (old or new) or absent, every partial folder
//! marked, and at worst (between two renames) the previous results in
//! `<out>.replaced`, which the next run puts back before it starts.

use std::path::{Path, PathBuf};

use genu_report::INCOMPLETE_MARKER;

use crate::error::io;
use crate::{PipelineError, Result};

/// An output folder being written.
#[derive(Debug)]
pub struct Staged {
    target: PathBuf,
    staging: PathBuf,
}

/// `<out><suffix>` beside `out`.
fn sibling(out: &Path, suffix: &str) -> PathBuf {
    let mut name = out.file_name().unwrap_or_default().to_os_string();
    name.push(suffix);
    out.with_file_name(name)
}

/// The folder a command writes into before it replaces `out`.
pub fn staging_dir(out: &Path) -> PathBuf {
    sibling(out, ".incomplete")
}

/// Where the previous results wait while the new ones are renamed into place.
pub fn replaced_dir(out: &Path) -> PathBuf {
    sibling(out, ".replaced")
}

/// Whether a results folder is marked incomplete.
pub fn is_marked_incomplete(dir: &Path) -> bool {
    dir.join(INCOMPLETE_MARKER).exists()
}

fn mark(dir: &Path, why: &str) -> Result<()> {
    let file = dir.join(INCOMPLETE_MARKER);
    std::fs::write(&file, format!("{why}\n")).map_err(io("writing", &file))
}

fn remove(dir: &Path) -> Result<()> {
    match std::fs::remove_dir_all(dir) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(io("removing", dir)(e)),
        _ => Ok(()),
    }
}

impl Staged {
    /// Checks that `out` can be written and starts its staging folder
    /// (emptied, then marked incomplete). Before that it finishes what a
    /// killed run left: previous results waiting in `<out>.replaced` are put
    /// back when `<out>` is missing, else deleted.
    pub fn begin(out: &Path) -> Result<Staged> {
        if out.as_os_str().is_empty() || out.file_name().is_none() {
            return Err(PipelineError::Input(format!(
                "output folder '{}' has no name",
                out.display()
            )));
        }
        if out.exists() && !out.is_dir() {
            return Err(PipelineError::Input(format!(
                "output folder {} exists and is not a folder",
                out.display()
            )));
        }
        let replaced = replaced_dir(out);
        if replaced.is_dir() {
            if !out.exists() && !is_marked_incomplete(&replaced) {
                std::fs::rename(&replaced, out).map_err(io("restoring", &replaced))?;
            } else {
                remove(&replaced)?;
            }
        }
        let staging = staging_dir(out);
        remove(&staging)?;
        std::fs::create_dir_all(&staging).map_err(io("creating", &staging))?;
        mark(
            &staging,
            &format!(
                "Incomplete: genu is writing these results (or was stopped before it finished); they replace {} only when complete.",
                out.display()
            ),
        )?;
        Ok(Staged {
            target: out.to_path_buf(),
            staging,
        })
    }

    /// The folder to write into.
    pub fn dir(&self) -> &Path {
        &self.staging
    }

    /// The folder the results replace when complete.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Copies `sub` (a sub-folder of the previous results) into the staging
    /// folder, for inputs that live among the outputs (the MKO results of a
    /// `genu run` that `genu fdk` reads); returns the copy.
    pub fn keep(&self, sub: &Path) -> Result<PathBuf> {
        let from = self.target.join(sub);
        let to = self.staging.join(sub);
        copy_tree(&from, &to)?;
        Ok(to)
    }

    /// Renames the complete results into place and deletes the previous
    /// ones; returns the results folder.
    pub fn commit(self) -> Result<PathBuf> {
        let replaced = replaced_dir(&self.target);
        let had_previous = self.target.exists();
        if had_previous {
            std::fs::rename(&self.target, &replaced).map_err(io("moving aside", &self.target))?;
        }
        std::fs::rename(&self.staging, &self.target).map_err(io("renaming", &self.staging))?;
        let marker = self.target.join(INCOMPLETE_MARKER);
        std::fs::remove_file(&marker).map_err(io("removing", &marker))?;
        if had_previous {
            // Marked first, so that a folder half deleted is never taken for results.
            mark(&replaced, "Superseded results being deleted.")?;
            remove(&replaced)?;
        }
        Ok(self.target)
    }
}

fn copy_tree(from: &Path, to: &Path) -> Result<()> {
    std::fs::create_dir_all(to).map_err(io("creating", to))?;
    for entry in std::fs::read_dir(from).map_err(io("reading", from))? {
        let entry = entry.map_err(io("reading", from))?;
        let (src, dst) = (entry.path(), to.join(entry.file_name()));
        if src.is_dir() {
            copy_tree(&src, &dst)?;
        } else {
            std::fs::copy(&src, &dst).map_err(io("copying", &src))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("genu_staged_{name}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("scratch");
        d
    }

    /// Results replace the previous ones only at commit; until then the
    /// previous ones are untouched and the new ones marked.
    #[test]
    fn results_replace_the_previous_ones_only_when_committed() {
        let root = scratch("commit");
        let out = root.join("results");
        std::fs::create_dir_all(&out).expect("previous");
        std::fs::write(out.join("old.csv"), "old").expect("old file");
        let s = Staged::begin(&out).expect("begin");
        std::fs::write(s.dir().join("new.csv"), "new").expect("new file");
        assert!(out.join("old.csv").is_file() && !out.join("new.csv").exists());
        assert!(is_marked_incomplete(s.dir()));
        let done = s.commit().expect("commit");
        assert!(done.join("new.csv").is_file() && !done.join("old.csv").exists());
        assert!(!is_marked_incomplete(&done));
        assert!(!staging_dir(&out).exists() && !replaced_dir(&out).exists());
        let _ = std::fs::remove_dir_all(&root);
    }

    /// A run killed between its two renames left the previous results in
    /// `.replaced`: the next run puts them back before starting; a stale
    /// staging folder is emptied.
    #[test]
    fn previous_results_left_aside_are_restored() {
        let root = scratch("restore");
        let out = root.join("results");
        let aside = replaced_dir(&out);
        std::fs::create_dir_all(&aside).expect("aside");
        std::fs::write(aside.join("old.csv"), "old").expect("old file");
        std::fs::create_dir_all(staging_dir(&out)).expect("stale staging");
        std::fs::write(staging_dir(&out).join("half.csv"), "x").expect("stale file");
        let s = Staged::begin(&out).expect("begin");
        assert!(out.join("old.csv").is_file(), "previous results restored");
        assert!(!s.dir().join("half.csv").exists(), "stale staging emptied");
        let _ = std::fs::remove_dir_all(&root);
    }

    /// An output path that is a file is refused before anything is written.
    #[test]
    fn an_output_path_that_is_a_file_is_an_error() {
        let root = scratch("file");
        let out = root.join("results");
        std::fs::write(&out, "not a folder").expect("file");
        let e = Staged::begin(&out).expect_err("an error").to_string();
        assert!(e.contains("not a folder"), "{e}");
        assert!(!staging_dir(&out).exists());
        let _ = std::fs::remove_dir_all(&root);
    }
}
