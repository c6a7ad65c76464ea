//! What the end-to-end tests share: the project's files and a trial folder
//! of the shipped synthetic lunges.

use std::path::{Path, PathBuf};

/// A file or folder of the project, by its path from the project's root.
pub fn project(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
}

/// `dir/lunge_folder`: a trial folder with the synthetic lunges' standing
/// trial and the lunge to 20 deg, calibrated on the anatomical markers.
pub fn lunge_20_folder(dir: &Path) -> PathBuf {
    let folder = dir.join("lunge_folder");
    std::fs::create_dir_all(&folder).expect("folder");
    let src = project("trials/synthetic_lunges");
    let abs = |f: &str| src.join(f).display().to_string().replace('\\', "/");
    let toml = format!(
        "model = \"{}\"\nlab_frame = \"z_up\"\nmarker_set = \"{}\"\n[standing]\nname = \"standing\"\nmarkers = \"{}\"\n[[dynamic]]\nname = \"lunge_20\"\nmarkers = \"{}\"\n[calibration]\nenabled = true\ntechnical_weight = 0.0\n[mko]\ncutoff_hz = 6.0\n",
        project("models/lenhart2015").display().to_string().replace('\\', "/"),
        abs("markers.toml"),
        abs("standing.c3d"),
        abs("lunge_20.c3d")
    );
    std::fs::write(folder.join("trial.toml"), toml).expect("trial.toml");
    folder
}
