//! `genu run TRIAL_DIR` (standing calibration, MKO, FDK with recruitment
//! inside) and `genu fdk TRIAL_DIR` (FDK from the MKO results already
//! written): the per-frame outputs of genu_fdk::output in the output folder,
//! written aside and renamed into place when complete ([`crate::results`]).

use std::path::{Path, PathBuf};

use genu_fdk::trial::TrialInput;

use crate::jobs::{mko_jobs, run_jobs, write_run, Job};
use crate::models::LoadedModel;
use crate::results::Staged;
use crate::{say, summary, FdkSettings, Outcome, PipelineError, Result, ResultExt};

/// What `genu run` and `genu fdk` are asked to do.
#[derive(Debug, Clone, Default)]
pub struct TrialRequest {
    /// Trial folder with trial.toml.
    pub trial_dir: PathBuf,
    /// Model folder; else trial.toml's `model`, else the embedded default.
    pub model: Option<PathBuf>,
    /// Output folder; default results/<trial folder name>.
    pub out: Option<PathBuf>,
    /// `genu fdk` only: the MKO results to read; default TRIAL_DIR/mko.
    pub mko: Option<PathBuf>,
    /// Only these dynamic trials of trial.toml (by name); empty: all.
    pub trials: Vec<String>,
    /// FDK settings.
    pub fdk: FdkSettings,
}

/// The name of a trial folder (its results' sub-folder).
pub fn folder_name(dir: &Path) -> String {
    dir.canonicalize()
        .ok()
        .and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_else(|| "trial".into())
}

/// trial.toml with only the dynamic trials named (all when none is).
pub fn read_config(dir: &Path, only: &[String]) -> Result<genu_mko::TrialConfig> {
    let mut cfg =
        genu_mko::TrialConfig::read(dir).step(|| format!("trial folder {}", dir.display()))?;
    if let Some(unknown) = only
        .iter()
        .find(|n| !cfg.dynamic.iter().any(|d| &d.name == *n))
    {
        let known: Vec<&str> = cfg.dynamic.iter().map(|d| d.name.as_str()).collect();
        return Err(PipelineError::Input(format!(
            "{}: no dynamic trial '{unknown}' (it has: {})",
            dir.join("trial.toml").display(),
            known.join(", ")
        )));
    }
    if !only.is_empty() {
        cfg.dynamic.retain(|d| only.contains(&d.name));
    }
    Ok(cfg)
}

/// What both commands start from: trial.toml, the model and the output
/// folder, checked and staged before any computation.
struct Opened {
    cfg: genu_mko::TrialConfig,
    loaded: LoadedModel,
    folder: String,
    staged: Staged,
}

fn open(req: &TrialRequest) -> Result<Opened> {
    let cfg = read_config(&req.trial_dir, &req.trials)?;
    let loaded =
        crate::models::load_for_trial(req.model.as_deref(), &req.trial_dir, cfg.model.as_deref())?;
    req.fdk.options()?;
    let folder = folder_name(&req.trial_dir);
    let out = req
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("results").join(&folder));
    if out.join(crate::main_job::RUN_FILE).is_file() {
        // One trial's run must not replace a whole results folder.
        return Err(PipelineError::Input(format!(
            "{} holds the main job's results (it has {}); give its trial sub-folder or another folder as --out",
            out.display(),
            crate::main_job::RUN_FILE
        )));
    }
    let staged = Staged::begin(&out)?;
    say!("model: {}", loaded.source);
    Ok(Opened {
        cfg,
        loaded,
        folder,
        staged,
    })
}

fn finish(
    jobs: Vec<Job<'_>>,
    settings: &FdkSettings,
    opened: &Opened,
) -> Result<Vec<crate::jobs::TrialRun>> {
    let runs = run_jobs(jobs, settings)?;
    for r in &runs {
        write_run(r, &opened.loaded, opened.staged.dir())?;
    }
    Ok(runs)
}

fn commit(opened: Opened, runs: &[crate::jobs::TrialRun]) -> Result<Outcome> {
    let out = opened.staged.commit()?;
    say!("wrote {}", out.display());
    Ok(summary::report(runs))
}

/// `genu run`: calibration, MKO and FDK of a trial folder.
pub fn run(req: &TrialRequest) -> Result<Outcome> {
    let opened = open(req)?;
    let (jobs, _) = mko_jobs(
        &opened.loaded,
        &req.trial_dir,
        &opened.cfg,
        &opened.folder,
        opened.staged.dir(),
    )?;
    let runs = finish(jobs, &req.fdk, &opened)?;
    commit(opened, &runs)
}

/// `genu fdk`: FDK from the MKO results in `--mko` (default TRIAL_DIR/mko).
/// MKO results inside the output folder (as `genu run` writes them) are
/// carried into the new results.
pub fn fdk(req: &TrialRequest) -> Result<Outcome> {
    let opened = open(req)?;
    let mut mko = req.mko.clone();
    if let Some(m) = &mko {
        if let Ok(inside) = m.strip_prefix(opened.staged.target()) {
            mko = Some(opened.staged.keep(inside)?);
        }
    }
    let trials = crate::mko_results::from_mko(
        &opened.loaded.model,
        &req.trial_dir,
        mko.as_deref(),
        None,
        &opened.cfg,
    )?;
    let jobs = trials
        .into_iter()
        .map(|t| Job {
            folder: opened.folder.clone(),
            model: &opened.loaded,
            input: TrialInput {
                name: t.name,
                times: t.kin.times,
                q: t.kin.q,
                qd: t.kin.qd,
                qdd: t.kin.qdd,
                loads: t.loads,
                muscle_inputs: Vec::new(),
            },
            mko_seconds: 0.0,
        })
        .collect();
    let runs = finish(jobs, &req.fdk, &opened)?;
    commit(opened, &runs)
}
