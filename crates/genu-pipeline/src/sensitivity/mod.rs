//! `genu sensitivity TRIAL_DIR` and `genu sensitivity merge`: a global
//! sensitivity study of one trial's FDK outputs over uncertain model
//! parameters (docs/method.md section 11; the statistics in genu-sensitivity).
//!
//! Each row of the sample plan is one sample: the parameters' values applied
//! to a clone of the model, the FDK options and (for marker parameters) the
//! markers before calibration and MKO ([`apply`]), then FDK of the trial.
//! Rows run in parallel and are written in row order as they finish, so
//! that the files do not depend on the thread count, and a shard
//! (`--shard K/N`) writes exactly the lines of its rows in the whole study:
//! merging the parts in order gives the whole study's files byte for byte.
//! The summaries ([`summary`]) are a second pass over those files.
//!
//! A study folder (written aside and renamed into place when complete):
//! - `study.toml`: the trial and its frames solved ([`FrameSelection`]),
//!   the plan (design, seed, samples, rows), the FDK settings and the
//!   measures; `parameters.toml`: the parameter file;
//! - `samples.csv`: per row its role in the plan, the parameters' values
//!   (`<name>_<unit>`) and how many frames converged and were valid;
//! - `frames.csv`: per row and frame (counted among the frames solved) the
//!   time, the converged and valid flags and the measures
//!   ([`measure_columns`]);
//! - a whole study (not a shard) also has the summaries: `bands.csv`,
//!   `scalars.csv` and `indices.csv` ([`summary`]).
//!
//! A shard's folder has `shard.toml` (K, N and its rows) and no summaries.

pub mod apply;
pub mod summary;

use std::fs::File;
use std::io::{BufWriter, IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use genu_fdk::checks::{flag_frames, Limits};
use genu_fdk::trial::{solve_trial, TrialInput};
use genu_fdk::{Fdk, FrameResult};
use genu_model::{Model, TriangleMesh};
use genu_sensitivity::{ParameterSpace, Role, SamplePlan};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::io;
use crate::log::{verbosity, Verbosity};
use crate::models::LoadedModel;
use crate::results::Staged;
use crate::{say, FdkSettings, PipelineError, Result, ResultExt};
use apply::Applied;

/// The default parameter file (embedded).
pub const DEFAULT_PARAMETERS: &str =
    include_str!("../../../genu-sensitivity/parameters/default.toml");

/// The study's description in its folder.
pub const STUDY_FILE: &str = "study.toml";
/// The parameter file, as the study read it.
pub const PARAMETERS_FILE: &str = "parameters.toml";
/// Per row: role and parameter values.
pub const SAMPLES_FILE: &str = "samples.csv";
/// Per row and frame: flags and measures.
pub const FRAMES_FILE: &str = "frames.csv";
/// A shard's place in the study.
pub const SHARD_FILE: &str = "shard.toml";

/// The sample plan's design.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Design {
    /// Saltelli's plan on a scrambled Sobol sequence: Sobol indices.
    Saltelli,
    /// A Latin hypercube: PRCC.
    LatinHypercube,
}

/// What `genu sensitivity` is asked to do.
#[derive(Debug, Clone)]
pub struct SensitivityRequest {
    /// Trial folder with trial.toml.
    pub trial_dir: PathBuf,
    /// The dynamic trial; None: the folder's only one.
    pub trial: Option<String>,
    /// Model folder; else trial.toml's, else the embedded default.
    pub model: Option<PathBuf>,
    /// FDK runs of the study (rows of the plan; a Saltelli plan takes the
    /// largest multiple of parameters + 2 not above it).
    pub samples: usize,
    /// Seed of the plan and of the noise.
    pub seed: u32,
    /// The parameter file; None: [`DEFAULT_PARAMETERS`].
    pub parameters: Option<PathBuf>,
    /// The plan's design.
    pub design: Design,
    /// Shard K of N (1-based); (1, 1) for the whole study.
    pub shard: (usize, usize),
    /// Output folder; default results/sensitivity/<trial>.
    pub out: Option<PathBuf>,
    /// The trial's frames studied: `first..end` (end None: the last) every
    /// `step`-th; the whole trial by default.
    pub frames: FrameSelection,
    /// FDK settings (threads: samples run in parallel).
    pub fdk: FdkSettings,
}

/// Which of the trial's frames a study solves (0-based, after MKO): fewer
/// frames make a quick study, e.g. a test or a first look.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameSelection {
    /// The first frame.
    pub first: usize,
    /// One past the last frame; None: the trial's end.
    pub end: Option<usize>,
    /// Every `step`-th frame from `first` (1: all).
    pub step: usize,
}

impl Default for FrameSelection {
    fn default() -> Self {
        FrameSelection {
            first: 0,
            end: None,
            step: 1,
        }
    }
}

impl FrameSelection {
    /// The frames of a trial of `frames` frames; an error when none is left.
    pub fn indices(&self, frames: usize) -> Result<Vec<usize>> {
        let end = self.end.unwrap_or(frames).min(frames);
        let ks: Vec<usize> = (self.first..end).step_by(self.step.max(1)).collect();
        if ks.is_empty() || self.step == 0 {
            return Err(PipelineError::Input(format!(
                "--frames {}..{} every {}: no frame of the trial's {frames}",
                self.first,
                self.end.map_or(String::new(), |e| e.to_string()),
                self.step
            )));
        }
        Ok(ks)
    }
}

/// `study.toml`: everything that defines a study's numbers (never the
/// machine, the thread count or the shard), so that the parts of one study
/// carry the same file and merging can check it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Study {
    /// The trial folder's name.
    pub trial_folder: String,
    /// The dynamic trial.
    pub trial: String,
    /// The model's name.
    pub model: String,
    /// The plan's design.
    pub design: Design,
    /// The seed.
    pub seed: u32,
    /// The samples asked for.
    pub samples: usize,
    /// Rows (FDK runs) of the plan.
    pub rows: usize,
    /// Base points of a Saltelli plan (rows of a Latin hypercube).
    pub base: usize,
    /// The frames solved, of the trial's after MKO.
    pub selection: FrameSelection,
    /// Frames solved per sample.
    pub frames: usize,
    /// Whether each sample ran its own calibration and MKO.
    pub mko_per_sample: bool,
    /// FDK settings other than the thread count.
    pub fdk: String,
    /// The measures of `frames.csv`, TF flexion first.
    pub measures: Vec<String>,
}

impl Study {
    /// The sample plan it defines, over `dims` parameters.
    pub fn plan(&self, dims: usize) -> Result<SamplePlan> {
        match self.design {
            Design::Saltelli => SamplePlan::saltelli(self.base, dims, self.seed),
            Design::LatinHypercube => SamplePlan::latin_hypercube(self.base, dims, self.seed),
        }
        .map_err(|e| PipelineError::Input(e.to_string()))
    }

    /// Reads `study.toml` and `parameters.toml` of a study folder.
    pub fn read(dir: &Path) -> Result<(Study, ParameterSpace, String)> {
        let path = dir.join(STUDY_FILE);
        let text = std::fs::read_to_string(&path).map_err(io("reading", &path))?;
        let study: Study = toml::from_str(&text)
            .map_err(|e| PipelineError::Input(format!("{}: {e}", path.display())))?;
        let ppath = dir.join(PARAMETERS_FILE);
        let space = ParameterSpace::read(&ppath).step(|| format!("study {}", dir.display()))?;
        Ok((study, space, text))
    }
}

/// `shard.toml`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Shard {
    shard: usize,
    of: usize,
    first_row: usize,
    end_row: usize,
}

/// The measures of `frames.csv` for a knee with these ligaments and
/// contact sites: TF flexion (driven), the 17 clinical measures, each
/// contact site's force magnitude, each ligament's force and the patellar
/// tendon's (as the FDK output files name them).
pub fn measure_columns(fdk: &Fdk) -> Vec<String> {
    let groups = genu_fdk::output::ligament_groups(&fdk.bundle_names());
    genu_fdk::output::measure_columns()
        .into_iter()
        .chain(fdk.site_names().iter().map(|s| format!("{s}_total_N")))
        .chain(groups.iter().map(|g| format!("{g}_N")))
        .chain(["patellar_tendon_N".to_string()])
        .collect()
}

/// A frame's values of [`measure_columns`].
fn frame_values(r: &FrameResult, groups: &[String], bundles: &[String]) -> Vec<f64> {
    r.measures
        .row()
        .into_iter()
        .chain(r.sites.iter().map(|s| s.force.norm()))
        .chain(genu_fdk::output::ligament_forces(groups, bundles, r))
        .collect()
}

/// A number as the study's CSV files write it: shortest round-trip decimal,
/// empty when not finite (as genu_io::csv).
fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v}")
    } else {
        String::new()
    }
}

/// Everything the rows of a study share.
struct Setup {
    study: Study,
    space: ParameterSpace,
    parameters_text: String,
    plan: SamplePlan,
    applied: Applied,
    loaded: LoadedModel,
    meshes: Vec<(String, TriangleMesh)>,
    cfg: genu_mko::TrialConfig,
    /// The trial read and checked, for per-sample MKO.
    folder: Option<genu_mko::LoadedFolder>,
    /// The trial's input when MKO runs once.
    input: Option<TrialInput>,
    /// The nominal MKO's frame times (s), for a sample whose own MKO fails.
    times: Vec<f64>,
    trial_dir: PathBuf,
    /// The trial's frames the study solves.
    selection: FrameSelection,
}

/// Every mesh the model names, read once for all samples.
fn read_meshes(loaded: &LoadedModel) -> Result<Vec<(String, TriangleMesh)>> {
    let mut out: Vec<(String, TriangleMesh)> = Vec::new();
    for c in &loaded.model.contact_meshes {
        for f in std::iter::once(&c.mesh_file).chain(c.back_mesh_file.iter()) {
            if !out.iter().any(|(n, _)| n == f) {
                out.push((f.clone(), loaded.mesh(f)?));
            }
        }
    }
    Ok(out)
}

impl Setup {
    fn fdk(&self, model: &Model, tone: Option<f64>, settings: &FdkSettings) -> Result<Fdk> {
        let mut options = settings.options()?;
        // No time limit per frame unless asked: a limit reached in one run
        // and not in another (CPU time varies a little) would change the numbers, and a study
        // gives the same bytes wherever it runs (the iteration cap bounds
        // a frame's work).
        if settings.frame_time_limit.is_none() {
            options.newton.time_limit = None;
        }
        if let Some(t) = tone {
            options.tone = t;
        }
        Fdk::new(
            model,
            |f| {
                self.meshes
                    .iter()
                    .find(|(n, _)| n == f)
                    .map(|(_, m)| m.clone())
                    .ok_or_else(|| format!("mesh {f} is not read"))
            },
            options,
        )
        .step(|| format!("FDK knee of {}", self.loaded.source))
    }

    /// The trial's input from a processed folder.
    fn trial_input(&self, processed: &genu_mko::Processed) -> Result<TrialInput> {
        let (data, fit, kin) = &processed.trials[0];
        let entry = &self.cfg.dynamic[0];
        let xml = entry
            .external_loads
            .as_ref()
            .map(|x| self.trial_dir.join(x));
        let input = genu_fdk::trial::trial_input(
            &self.loaded.model,
            data,
            fit,
            kin,
            self.cfg.mko.cutoff_hz,
            xml.as_deref(),
        )
        .step(|| format!("trial '{}'", fit.name))?;
        let ks = self.selection.indices(input.frames())?;
        Ok(match ks.len() == input.frames() {
            true => input,
            false => input.select(&ks),
        })
    }

    /// The samples.csv line of a row (its values, then its converged and
    /// valid frame counts).
    fn sample_line(&self, row: usize, values: &[f64], converged: usize, valid: usize) -> String {
        let role = match self.plan.role(row) {
            Role::A(j) => format!("{j},A"),
            Role::B(j) => format!("{j},B"),
            Role::AB(j, i) => format!("{j},AB:{}", self.space.parameters()[i].name),
            Role::Sample(j) => format!("{j},sample"),
        };
        let mut sample = format!("{row},{role}");
        for v in values {
            sample.push(',');
            sample.push_str(&num(*v));
        }
        sample.push_str(&format!(",{converged},{valid}\n"));
        sample
    }

    /// One row: its samples.csv line and frames.csv lines. A sample whose
    /// own calibration or MKO fails (its marker offsets and noise) is a
    /// missing row, warned of: every frame unconverged with no values, at
    /// the nominal frames' times; the study goes on and its summaries
    /// leave the row out.
    fn row(&self, row: usize, settings: &FdkSettings) -> Result<(String, String)> {
        let values = self.space.values(&self.plan.point(row));
        let (model, tone) = self.applied.model(&self.loaded.model, &values)?;
        let own;
        let input = match (&self.input, &self.folder) {
            (Some(i), _) => i,
            (None, Some(folder)) => {
                let mut folder = folder.clone();
                self.applied
                    .markers(&mut folder, &values, self.study.seed, row);
                let own_input = genu_mko::process_loaded(&self.loaded.model, &self.cfg, folder)
                    .step(|| format!("MKO of sample row {row}"))
                    .and_then(|p| self.trial_input(&p));
                match own_input {
                    Ok(i) if i.frames() == self.times.len() => own = i,
                    other => {
                        let why = match other {
                            Ok(i) => format!(
                                "{} frames, not the nominal {}",
                                i.frames(),
                                self.times.len()
                            ),
                            Err(e) => causes(&e),
                        };
                        eprintln!("warning: sample row {row} is missing: {why}");
                        let mut frames = String::new();
                        for (k, t) in self.times.iter().enumerate() {
                            frames.push_str(&format!("{row},{k},{},0,0", num(*t)));
                            frames.push_str(&",".repeat(self.study.measures.len()));
                            frames.push('\n');
                        }
                        return Ok((self.sample_line(row, &values, 0, 0), frames));
                    }
                }
                &own
            }
            (None, None) => unreachable!("a study has its input or its folder"),
        };
        let fdk = self.fdk(&model, tone, settings)?;
        let results = solve_trial(&fdk, input, None, |_| {});
        let flags = flag_frames(&model, input, &results, &Limits::default());
        let bundles = fdk.bundle_names();
        let groups = genu_fdk::output::ligament_groups(&bundles);
        let width = self.study.measures.len();
        let mut frames = String::new();
        let (mut converged, mut valid) = (0, 0);
        for (k, (r, flag)) in results.iter().zip(&flags).enumerate() {
            let (c, v, vals) = match r {
                Ok(f) => (
                    f.converged,
                    flag.is_none(),
                    frame_values(f, &groups, &bundles),
                ),
                Err(_) => (false, false, vec![f64::NAN; width]),
            };
            converged += usize::from(c);
            valid += usize::from(v);
            frames.push_str(&format!(
                "{row},{k},{},{},{}",
                num(input.times[k]),
                u8::from(c),
                u8::from(v)
            ));
            for x in vals {
                frames.push(',');
                frames.push_str(&num(x));
            }
            frames.push('\n');
        }
        Ok((self.sample_line(row, &values, converged, valid), frames))
    }
}

/// An error and its causes, each left out when an earlier message quotes it.
fn causes(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(c) = source {
        let t = c.to_string();
        if !text.contains(&t) {
            text.push_str(": ");
            text.push_str(&t);
        }
        source = c.source();
    }
    text
}

/// The header of samples.csv.
fn samples_header(space: &ParameterSpace, applied: &Applied) -> String {
    let mut h = "row,base_point,role".to_string();
    for (i, p) in space.parameters().iter().enumerate() {
        h.push_str(&format!(",{}_{}", p.name, applied.unit(i)));
    }
    h.push_str(",converged_frames,valid_frames\n");
    h
}

/// The header of frames.csv.
fn frames_header(study: &Study) -> String {
    format!(
        "row,frame,time_s,converged,valid,{}\n",
        study.measures.join(",")
    )
}

/// trial.toml with the study's one trial.
fn one_trial(req: &SensitivityRequest) -> Result<genu_mko::TrialConfig> {
    let only: Vec<String> = req.trial.iter().cloned().collect();
    let cfg = crate::trial::read_config(&req.trial_dir, &only)?;
    if cfg.dynamic.len() != 1 {
        let names: Vec<&str> = cfg.dynamic.iter().map(|d| d.name.as_str()).collect();
        return Err(PipelineError::Input(format!(
            "{}: a study is of one trial; name it with --trial (it has: {})",
            req.trial_dir.join("trial.toml").display(),
            names.join(", ")
        )));
    }
    Ok(cfg)
}

fn setup(req: &SensitivityRequest, cfg: genu_mko::TrialConfig) -> Result<Setup> {
    let loaded =
        crate::models::load_for_trial(req.model.as_deref(), &req.trial_dir, cfg.model.as_deref())?;
    let (parameters_text, file) = match &req.parameters {
        Some(p) => (
            std::fs::read_to_string(p).map_err(io("reading", p))?,
            p.display().to_string(),
        ),
        None => (
            DEFAULT_PARAMETERS.to_string(),
            "the default parameter file".to_string(),
        ),
    };
    let space = ParameterSpace::from_toml(&parameters_text)
        .map_err(|e| PipelineError::Input(format!("{file}: {e}")))?;
    let markers = cfg
        .marker_set(&loaded.model, &req.trial_dir)
        .step(|| format!("trial folder {}", req.trial_dir.display()))?;
    let applied = Applied::new(&space, &loaded.model, &markers, &file)?;
    let k = space.len();
    // A Saltelli plan's rows come in groups of k + 2 per base point.
    let base = match req.design {
        Design::Saltelli => req.samples / (k + 2),
        Design::LatinHypercube => req.samples,
    };
    if base < 2 {
        let need = match req.design {
            Design::Saltelli => format!("a Saltelli plan over {k} parameters needs at least {} samples (2 base points of {} runs; fewer samples can give bands with --plan latin-hypercube)", 2 * (k + 2), k + 2),
            Design::LatinHypercube => "a Latin hypercube needs at least 2 samples".into(),
        };
        return Err(PipelineError::Input(format!(
            "--samples {}: {need}",
            req.samples
        )));
    }
    let mut study = Study {
        trial_folder: crate::trial::folder_name(&req.trial_dir),
        trial: cfg.dynamic[0].name.clone(),
        model: loaded.model.name.clone(),
        design: req.design,
        seed: req.seed,
        samples: req.samples,
        rows: 0,
        base,
        selection: req.frames,
        frames: 0,
        mko_per_sample: applied.needs_mko(),
        fdk: format!(
            "{:?}",
            FdkSettings {
                threads: None,
                ..req.fdk.clone()
            }
        ),
        measures: Vec::new(),
    };
    let plan = study.plan(k)?;
    study.rows = plan.rows();
    // Every row's values must apply before any FDK runs.
    for row in 0..plan.rows() {
        applied
            .model(&loaded.model, &space.values(&plan.point(row)))
            .map_err(|e| PipelineError::Input(format!("{file}: row {row}: {e}")))?;
    }
    let meshes = read_meshes(&loaded)?;
    let t0 = Instant::now();
    let folder = genu_mko::load_folder(&loaded.model, &req.trial_dir, &cfg)
        .step(|| format!("trial folder {}", req.trial_dir.display()))?;
    let mut s = Setup {
        study,
        space,
        parameters_text,
        plan,
        applied,
        meshes,
        cfg,
        folder: None,
        input: None,
        times: Vec::new(),
        trial_dir: req.trial_dir.clone(),
        selection: req.frames,
        loaded,
    };
    // The nominal MKO: the trial's frames, and the input of every sample
    // when no parameter changes the markers.
    let processed = genu_mko::process_loaded(&s.loaded.model, &s.cfg, folder.clone())
        .step(|| format!("trial folder {}", req.trial_dir.display()))?;
    let input = s.trial_input(&processed)?;
    say!(
        "study of {} / {}: {} parameters, {} rows ({:?}, seed {}), {} frames; nominal calibration and MKO {:.1} s{}",
        s.study.trial_folder,
        s.study.trial,
        s.space.len(),
        s.study.rows,
        s.study.design,
        req.seed,
        input.frames(),
        t0.elapsed().as_secs_f64(),
        if s.study.mko_per_sample {
            " (marker parameters: MKO again per sample)"
        } else {
            ""
        }
    );
    s.study.frames = input.frames();
    s.times = input.times.clone();
    let fdk = s.fdk(&s.loaded.model, None, &req.fdk)?;
    s.study.measures = measure_columns(&fdk);
    if s.study.mko_per_sample {
        s.folder = Some(folder);
    } else {
        s.input = Some(input);
    }
    Ok(s)
}

fn write_file(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(io("writing", path))
}

fn create(path: &Path) -> Result<BufWriter<File>> {
    Ok(BufWriter::new(
        File::create(path).map_err(io("creating", path))?,
    ))
}

fn study_text(study: &Study) -> Result<String> {
    toml::to_string(study).map_err(|e| PipelineError::Input(format!("study.toml: {e}")))
}

/// `genu sensitivity TRIAL_DIR`: the rows of the shard asked for, then
/// (for a whole study) the summaries.
pub fn run(req: &SensitivityRequest) -> Result<PathBuf> {
    let (k, n) = req.shard;
    let cfg = one_trial(req)?;
    let out = req.out.clone().unwrap_or_else(|| {
        PathBuf::from("results")
            .join("sensitivity")
            .join(&cfg.dynamic[0].name)
    });
    let staged = Staged::begin(&out)?;
    let s = setup(req, cfg)?;
    let rows = s
        .plan
        .shard(k, n)
        .map_err(|e| PipelineError::Input(format!("--shard {k}/{n}: {e}")))?;
    let dir = staged.dir();
    write_file(&dir.join(STUDY_FILE), &study_text(&s.study)?)?;
    write_file(&dir.join(PARAMETERS_FILE), &s.parameters_text)?;
    if n > 1 {
        let shard = Shard {
            shard: k,
            of: n,
            first_row: rows.start,
            end_row: rows.end,
        };
        let text = toml::to_string(&shard)
            .map_err(|e| PipelineError::Input(format!("shard.toml: {e}")))?;
        write_file(&dir.join(SHARD_FILE), &text)?;
    }
    let (spath, fpath) = (dir.join(SAMPLES_FILE), dir.join(FRAMES_FILE));
    let (mut samples, mut frames) = (create(&spath)?, create(&fpath)?);
    samples
        .write_all(samples_header(&s.space, &s.applied).as_bytes())
        .map_err(io("writing", &spath))?;
    frames
        .write_all(frames_header(&s.study).as_bytes())
        .map_err(io("writing", &fpath))?;
    let pool = req.fdk.pool()?;
    // A bar on a terminal; a line per batch in a log (a batch job's stderr).
    let terminal = std::io::stderr().is_terminal();
    let bar = match terminal {
        true => crate::jobs::progress_bar(rows.len(), "samples"),
        false => indicatif::ProgressBar::hidden(),
    };
    let t0 = Instant::now();
    let mut done = 0;
    // Batches of a few rows per thread, each written in row order when done:
    // memory holds one batch, whatever the study's size.
    let batch = 4 * req.fdk.thread_count().max(1);
    let all: Vec<usize> = rows.clone().collect();
    for chunk in all.chunks(batch) {
        let lines: Vec<Result<(String, String)>> = pool.install(|| {
            chunk
                .par_iter()
                .map(|&r| {
                    let line = s.row(r, &req.fdk);
                    bar.inc(1);
                    line
                })
                .collect()
        });
        for l in lines {
            let (sample, frame) = l?;
            samples
                .write_all(sample.as_bytes())
                .map_err(io("writing", &spath))?;
            frames
                .write_all(frame.as_bytes())
                .map_err(io("writing", &fpath))?;
        }
        done += chunk.len();
        if !terminal && verbosity() >= Verbosity::Normal {
            eprintln!(
                "sensitivity: {done}/{} samples, {:.0} s",
                rows.len(),
                t0.elapsed().as_secs_f64()
            );
        }
    }
    bar.finish_and_clear();
    samples.flush().map_err(io("writing", &spath))?;
    frames.flush().map_err(io("writing", &fpath))?;
    drop((samples, frames));
    say!(
        "{} rows of shard {k}/{n} in {:.1} s ({:.2} s per sample)",
        rows.len(),
        t0.elapsed().as_secs_f64(),
        t0.elapsed().as_secs_f64() / rows.len().max(1) as f64
    );
    if n == 1 {
        summary::write(dir, &s.study, &s.space, &s.plan)?;
    }
    let out = staged.commit()?;
    say!("wrote {}", out.display());
    Ok(out)
}

/// `genu sensitivity merge PARTS... --out DIR`: the parts of one study (the
/// same study.toml and parameters, shards 1..N each once) concatenated in
/// shard order, then the summaries: the files of the unsharded study.
pub fn merge(parts: &[PathBuf], out: &Path) -> Result<PathBuf> {
    if parts.is_empty() {
        return Err(PipelineError::Input(
            "merge needs the parts' folders".into(),
        ));
    }
    let mut read = Vec::new();
    for p in parts {
        if crate::results::is_marked_incomplete(p) {
            return Err(PipelineError::Input(format!(
                "{}: the part is marked incomplete",
                p.display()
            )));
        }
        let (study, space, text) = Study::read(p)?;
        let path = p.join(SHARD_FILE);
        let shard_text = std::fs::read_to_string(&path).map_err(io("reading", &path))?;
        let shard: Shard = toml::from_str(&shard_text)
            .map_err(|e| PipelineError::Input(format!("{}: {e}", path.display())))?;
        read.push((p.clone(), study, space, text, shard));
    }
    read.sort_by_key(|r| r.4.shard);
    let (first, study, space, text, _) = &read[0];
    let n = read[0].4.of;
    let ptext = std::fs::read_to_string(first.join(PARAMETERS_FILE))
        .map_err(io("reading", &first.join(PARAMETERS_FILE)))?;
    let mut next_row = 0;
    for (i, (p, _, sp, t, sh)) in read.iter().enumerate() {
        if t != text || sp != space {
            return Err(PipelineError::Input(format!(
                "{}: not the same study as {} (study.toml or parameters differ)",
                p.display(),
                first.display()
            )));
        }
        if sh.of != n || sh.shard != i + 1 || sh.first_row != next_row {
            return Err(PipelineError::Input(format!(
                "{}: shard {}/{} (rows {}..{}) where shard {}/{n} from row {next_row} was expected: merge needs every shard once",
                p.display(),
                sh.shard,
                sh.of,
                sh.first_row,
                sh.end_row,
                i + 1
            )));
        }
        next_row = sh.end_row;
    }
    if read.len() != n || next_row != study.rows {
        return Err(PipelineError::Input(format!(
            "{} parts of {n} shards cover rows 0..{next_row} of {}: merge needs every shard",
            read.len(),
            study.rows
        )));
    }
    let staged = Staged::begin(out)?;
    let dir = staged.dir();
    write_file(&dir.join(STUDY_FILE), text)?;
    write_file(&dir.join(PARAMETERS_FILE), &ptext)?;
    for name in [SAMPLES_FILE, FRAMES_FILE] {
        let path = dir.join(name);
        let mut w = create(&path)?;
        for (i, (p, ..)) in read.iter().enumerate() {
            let part = p.join(name);
            let text = std::fs::File::open(&part).map_err(io("reading", &part))?;
            let mut lines = std::io::BufRead::lines(std::io::BufReader::new(text));
            // The header once, from the first part.
            let header = lines.next().transpose().map_err(io("reading", &part))?;
            if i == 0 {
                if let Some(h) = header {
                    writeln!(w, "{h}").map_err(io("writing", &path))?;
                }
            }
            for line in lines {
                let line = line.map_err(io("reading", &part))?;
                writeln!(w, "{line}").map_err(io("writing", &path))?;
            }
        }
        w.flush().map_err(io("writing", &path))?;
    }
    let plan = study.plan(space.len())?;
    summary::write(dir, study, space, &plan)?;
    let out = staged.commit()?;
    say!("merged {} parts into {}", read.len(), out.display());
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_selection_is_clipped_to_the_trial_and_never_empty() {
        let all = FrameSelection::default();
        assert_eq!(all.indices(3).unwrap(), vec![0, 1, 2]);
        let some = FrameSelection {
            first: 20,
            end: Some(41),
            step: 10,
        };
        assert_eq!(some.indices(100).unwrap(), vec![20, 30, 40]);
        assert_eq!(some.indices(35).unwrap(), vec![20, 30]);
        assert!(some.indices(20).is_err());
        let zero = FrameSelection { step: 0, ..all };
        assert!(zero.indices(3).is_err());
    }
}
