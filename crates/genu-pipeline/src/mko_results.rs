//! A trial folder's MKO results read back (as `genu mko`, `genu run` and the
//! main job write them) with the trial's external loads: the input of
//! `genu fdk` and `genu recruit`.

use std::path::Path;

use genu_dynamics::{bind_loads, loads_at, ExternalLoad, Kinematics};
use genu_io::opensim::{read_sto, Table};
use genu_model::{CoordId, Model, MotionType};

use crate::{PipelineError, Result, ResultExt};

/// One trial's motion and loads.
pub struct MkoTrial {
    /// The trial's name in trial.toml (or the coordinate file's stem).
    pub name: String,
    /// Coordinates, speeds and accelerations per frame (SI).
    pub kin: Kinematics,
    /// External loads per frame.
    pub loads: Vec<Vec<ExternalLoad>>,
    /// Coupled coordinate, its driver and the curve (the MKO's couplings).
    pub couplings: Vec<(CoordId, CoordId, genu_model::Function)>,
}

fn input(message: String) -> PipelineError {
    PipelineError::Input(message)
}

/// The MKO results of every dynamic trial of the folder (in `mko`, default
/// DIR/mko), with its plates (on `plate_body`, default the knee's calcaneus).
pub fn from_mko(
    model: &Model,
    dir: &Path,
    mko: Option<&Path>,
    plate_body: Option<&str>,
    cfg: &genu_mko::TrialConfig,
) -> Result<Vec<MkoTrial>> {
    let mko = mko
        .map(Path::to_path_buf)
        .unwrap_or_else(|| dir.join("mko"));
    let mut out = Vec::new();
    for entry in &cfg.dynamic {
        let read_table = |suffix: &str| -> Result<(Table, std::path::PathBuf)> {
            let path = mko.join(format!("{}_mko_{suffix}", entry.name));
            let table = read_sto(&path).step(|| {
                format!(
                    "reading the MKO result {} (run `genu mko` first)",
                    path.display()
                )
            })?;
            Ok((table, path))
        };
        let (coordinates, path) = read_table("filtered.mot")?;
        let q = per_frame_si(model, &coordinates, &path)?;
        let (speeds, path) = read_table("speeds.sto")?;
        let qd = per_frame_si(model, &speeds, &path)?;
        let (accelerations, path) = read_table("accelerations.sto")?;
        let qdd = per_frame_si(model, &accelerations, &path)?;
        if qd.len() != q.len() || qdd.len() != q.len() {
            return Err(input(format!("trial '{}': the MKO coordinate, speed and acceleration files have different frame counts", entry.name)));
        }
        let kin = Kinematics {
            times: coordinates.time,
            q,
            qd,
            qdd,
            missing: Vec::new(),
        };
        let loads = if let Some(xml) = &entry.external_loads {
            let xml = dir.join(xml);
            let (ext, plates) = genu_io::opensim::read_external_loads_with_data(&xml)
                .step(|| format!("reading {}", xml.display()))?;
            let bound = bind_loads(model, &ext, plates, &xml)
                .step(|| format!("binding the loads of {}", xml.display()))?;
            loads_at(&bound, &kin.times)
        } else {
            let set = cfg
                .marker_set(model, dir)
                .step(|| format!("marker set of {}", dir.display()))?;
            let data = genu_mko::load_trial(cfg, dir, entry, &set)
                .step(|| format!("trial '{}'", entry.name))?;
            let body_name = plate_body.unwrap_or(genu_fdk::trial::plate_body(model));
            let body = model
                .body(body_name)
                .ok_or_else(|| input(format!("plate body '{body_name}' is not in the model")))?;
            let mut bound = Vec::new();
            for p in &data.plates {
                // Plate data at the frames: low-passed at the kinematics' cut-off, then interpolated.
                let plate = genu_io::signal::resample_plate(
                    p,
                    &kin.times,
                    cfg.mko.cutoff_hz,
                    genu_io::signal::DEFAULT_COP_THRESHOLD_N,
                )
                .step(|| format!("trial '{}': plate {}", entry.name, p.name))?;
                bound.push(genu_dynamics::BoundLoad {
                    name: p.name.clone(),
                    body,
                    plate,
                    frame: genu_dynamics::LoadFrame::Ground,
                });
            }
            loads_at(&bound, &kin.times)
        };
        let mut couplings = Vec::new();
        for c in &cfg.mko.coupling {
            let coupled = model.coordinate(&c.coordinate).ok_or_else(|| {
                input(format!("coupling of unknown coordinate '{}'", c.coordinate))
            })?;
            let driver = model.coordinate(&c.driver).ok_or_else(|| {
                input(format!(
                    "coupling driven by unknown coordinate '{}'",
                    c.driver
                ))
            })?;
            let mut f = c.function.clone();
            f.prepare()
                .step(|| format!("coupling curve of '{}'", c.coordinate))?;
            couplings.push((coupled, driver, f));
        }
        out.push(MkoTrial {
            name: entry.name.clone(),
            kin,
            loads,
            couplings,
        });
    }
    if out.is_empty() {
        return Err(input(format!(
            "{}: trial.toml lists no dynamic trial",
            dir.display()
        )));
    }
    Ok(out)
}

/// Rows of a coordinate table in model order, SI (degrees converted for
/// rotational coordinates when the header says so); every model coordinate
/// must be a column.
fn per_frame_si(model: &Model, table: &Table, path: &Path) -> Result<Vec<Vec<f64>>> {
    let deg = table.in_degrees == Some(true);
    let cols: Vec<(usize, f64)> = model
        .coordinates
        .iter()
        .map(|c| {
            let k = table
                .index(&c.name)
                .ok_or_else(|| input(format!("{}: no column '{}'", path.display(), c.name)))?;
            Ok((
                k,
                if deg && c.motion == MotionType::Rotational {
                    std::f64::consts::PI / 180.0
                } else {
                    1.0
                },
            ))
        })
        .collect::<Result<_>>()?;
    Ok(table
        .rows
        .iter()
        .map(|r| cols.iter().map(|&(k, s)| r[k] * s).collect())
        .collect())
}
