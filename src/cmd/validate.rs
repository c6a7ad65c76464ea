//! `genu validate dynamic-mri`: arguments for genu_pipeline::dynamic_mri.

use std::path::PathBuf;

use anyhow::{Context, Result};
use genu_kinematics::{forward_kinematics, Poses};
use genu_pipeline::dynamic_mri::MriRequest;

use crate::cmd_fdk::FdkArgs;

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    pub case: Case,
}

#[derive(clap::Subcommand)]
pub enum Case {
    /// The dynamic-MRI experiments of the Lenhart subject (passive, elastic, inertia).
    DynamicMri(MriArgs),
    /// The implant pose of a gait trial's right cycles against fluoroscopy (genu_eval::fluoroscopy).
    Fluoroscopy(FluoroArgs),
    /// OpenSim-JAM's ForsimTool cases on the same knee against its results (genu_pipeline::jam).
    Jam(crate::cmd_validate_jam::JamArgs),
}

#[derive(clap::Args)]
pub struct FluoroArgs {
    /// Trial folder (its trial.toml names the model and the trial's loads).
    #[arg(long, default_value = "trials/grand_challenge_dm")]
    pub trial_dir: PathBuf,
    /// The dynamic trial of trial.toml that was recorded with the fluoroscopy.
    #[arg(long, default_value = "ngait_tmf_slow1")]
    pub trial: String,
    /// The measured mean cycle, relative to the trial folder.
    #[arg(long, default_value = "fluoroscopy/Fluoroscopic Gait Data.sto")]
    pub measured: PathBuf,
    /// Where `genu run` wrote the trial's FDK files (<trial>_coordinates.sto, <trial>_fdk_status.csv).
    #[arg(long, default_value = "results/grand_challenge_dm")]
    pub results: PathBuf,
    /// The model frames whose relative pose is compared: moving, then reference.
    #[arg(long, default_value = "femur_implant")]
    pub moving_frame: String,
    #[arg(long, default_value = "tibia_implant")]
    pub reference_frame: String,
    /// Vertical force that marks a heel strike (N).
    #[arg(long, default_value_t = 15.0)]
    pub threshold: f64,
    /// A cycle with a longer gap between converged frames is left out (s).
    #[arg(long, default_value_t = 0.05)]
    pub max_gap: f64,
    #[arg(long, default_value = "results/fluoroscopy")]
    pub out: PathBuf,
}

#[derive(clap::Args)]
pub struct MriArgs {
    /// Folder of the experiment's files.
    #[arg(long, default_value = "trials/lenhart2015_dynamic_mri")]
    pub data: PathBuf,
    /// Model folder (the Lenhart knee); default DATA/../../models/lenhart2015 when present, else the embedded default.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Output folder, replaced when complete.
    #[arg(long, default_value = "results/dynamic_mri")]
    pub out: PathBuf,
    #[command(flatten)]
    pub fdk: FdkArgs,
}

pub fn run(args: Args) -> Result<()> {
    match args.case {
        Case::Fluoroscopy(a) => fluoroscopy(&a),
        Case::Jam(a) => crate::cmd_validate_jam::run(a),
        Case::DynamicMri(a) => {
            genu_pipeline::dynamic_mri::validate(&MriRequest {
                data: a.data,
                model: a.model,
                out: a.out,
                fdk: a.fdk.settings(),
            })?;
            Ok(())
        }
    }
}

/// `genu validate fluoroscopy`: the converged frames of the trial's FDK run,
/// the pose of one model frame relative to another per frame, per right
/// cycle against the measured mean cycle; `rms.csv` and `cycles.csv` in `--out`.
pub fn fluoroscopy(a: &FluoroArgs) -> Result<()> {
    use genu_eval::fluoroscopy as fl;
    let cfg = genu_mko::TrialConfig::read(&a.trial_dir)?;
    let loaded = genu_pipeline::models::load_for_trial(None, &a.trial_dir, cfg.model.as_deref())?;
    let model = &loaded.model;
    let frame = |n: &str| {
        model
            .frame(n)
            .with_context(|| format!("model {} has no frame '{n}'", loaded.source))
    };
    let (moving, reference) = (frame(&a.moving_frame)?, frame(&a.reference_frame)?);
    let entry = cfg
        .dynamic
        .iter()
        .find(|d| d.name == a.trial)
        .with_context(|| format!("{}: no dynamic trial '{}'", a.trial_dir.display(), a.trial))?;
    let xml = entry
        .external_loads
        .as_ref()
        .with_context(|| format!("trial '{}' has no external_loads", a.trial))?;
    let (loads, plates) = genu_io::opensim::read_external_loads_with_data(a.trial_dir.join(xml))?;
    let knee = model.knee.as_ref().context("the model has no [knee]")?;
    let (ft, fy) = fl::vertical_force_below(model, knee.tibia.body_id, &loads, &plates)
        .context("no external force acts below the knee's tibia")?;
    let strikes = fl::heel_strikes(&ft, &fy, a.threshold);
    let coords = a.results.join(format!("{}_coordinates.sto", a.trial));
    let table = genu_io::opensim::read_sto(&coords)?;
    let qs = genu_kinematics::motion::coordinates_from_table(
        model,
        &table,
        &coords.display().to_string(),
    )?;
    let converged = fl::read_converged(&a.results.join(format!("{}_fdk_status.csv", a.trial)))?;
    anyhow::ensure!(
        converged.len() == qs.len(),
        "{}: {} rows, the status file {}",
        coords.display(),
        qs.len(),
        converged.len()
    );
    let mut poses = Poses::new(model);
    let (mut times, mut sim) = (Vec::new(), Vec::new());
    for ((t, q), ok) in table.time.iter().zip(&qs).zip(&converged) {
        if *ok {
            forward_kinematics(model, q, &mut poses);
            times.push(*t);
            sim.push(fl::relative_pose(&poses.body, moving, reference));
        }
    }
    let measured = fl::read_fluoroscopy(&a.trial_dir.join(&a.measured))?;
    let c = fl::compare(&times, &sim, &strikes, &measured, a.max_gap);
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    std::fs::write(a.out.join("rms.csv"), fl::rms_csv(&c.rows))?;
    std::fs::write(
        a.out.join("cycles.csv"),
        fl::cycles_csv(&measured, &c.simulated, &c.per_cycle),
    )?;
    println!(
        "{}: {} heel strikes at {} N, {} cycles compared, {} left out (gaps), {} of {} frames converged",
        a.trial, strikes.len(), a.threshold, c.per_cycle.len(), c.skipped.len(), times.len(), qs.len()
    );
    print!("{}", fl::rms_csv(&c.rows));
    println!("wrote {}", a.out.display());
    Ok(())
}
