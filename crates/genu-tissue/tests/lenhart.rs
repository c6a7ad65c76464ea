//! Contact on the Lenhart 2015 knee meshes: hygiene, the four natural-knee
//! sites, and the analytic stiffness against central finite differences.

use genu_tissue::contact::{ContactMesh, ContactOptions, ContactPair, PressureLaw};
use genu_tissue::mesh::{check_mesh, read_stl};
use nalgebra::{Isometry3, Matrix6, Point3, Vector3, Vector6};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;
use std::sync::Arc;

fn geometry(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../models/lenhart2015/opensim/Geometry")
        .join(format!("lenhart2015-R-{name}.stl"))
}

fn load(name: &str) -> Arc<ContactMesh> {
    let mesh = read_stl(&geometry(name)).unwrap();
    Arc::new(ContactMesh::new(name, &mesh).unwrap())
}

#[test]
fn lenhart_meshes_are_clean() {
    for name in [
        "femur-cartilage",
        "tibia-cartilage",
        "patella-cartilage",
        "femur-subchondral-bone",
    ] {
        let m = read_stl(&geometry(name)).unwrap();
        let r = check_mesh(&m, 0.1);
        // Open surfaces (cartilage rims), but manifold and consistently
        // wound with outward normals; no slivers on the cartilages.
        assert_eq!(r.non_manifold_edges, 0, "{name}");
        assert_eq!(r.inconsistent_edges, 0, "{name}");
        assert_eq!(r.degenerate, 0, "{name}");
        assert!(r.signed_volume > 0.0, "{name}: inward normals");
        if name.ends_with("cartilage") {
            assert!(r.slivers.is_empty(), "{name}: slivers {:?}", r.slivers);
        }
        eprintln!(
            "{name}: {} vertices, {} triangles, boundary {}, non-manifold {}, inconsistent {}, volume {:.3e} m^3, slivers(q<0.1) {}, min quality {:.3}, edges {:.3}..{:.3} mm",
            r.vertices, r.triangles, r.boundary_edges, r.non_manifold_edges, r.inconsistent_edges,
            r.signed_volume, r.slivers.len(), r.min_quality, r.min_edge * 1e3, r.max_edge * 1e3
        );
    }
}

/// The four natural-knee sites on the Lenhart meshes, each body mesh loaded
/// and its BVH built once (the femoral cartilage is shared).
struct Knee {
    tf: ContactPair,
    pf: ContactPair,
    pb: ContactPair,
}

fn knee() -> Knee {
    knee_with(None)
}

/// The knee's three pairs, on the faceted target or its smooth surface of
/// support radius `smoothing`.
fn knee_with(smoothing: Option<f64>) -> Knee {
    let fem = load("femur-cartilage");
    let tib = load("tibia-cartilage");
    let pat = load("patella-cartilage");
    let bone = load("femur-subchondral-bone");
    let law = PressureLaw::default_linear();
    let opts = || ContactOptions {
        smoothing,
        ..ContactOptions::default()
    };
    let (mut tf, tib_casts) =
        ContactPair::with_fewer_casting("tf", tib, fem.clone(), &law, opts()).unwrap();
    assert!(tib_casts, "tibial cartilage has fewer triangles");
    // Medial/lateral split by the ML plane through the tibial origin: +z of
    // tibia_proximal_r points lateral on the right knee.
    tf.split_by_plane(
        &Point3::origin(),
        &Vector3::z(),
        ["tf_medial", "tf_lateral"],
    );
    let pf = ContactPair::new("pf", pat.clone(), fem, &law, opts()).unwrap();
    let pb = ContactPair::new("patella_bone", pat, bone, &law, opts()).unwrap();
    Knee { tf, pf, pb }
}

/// Default patella pose in femur_distal_r (pf_r joint default coordinates:
/// translations 53, 5, 4 mm, no rotation).
fn patella_default() -> Isometry3<f64> {
    Isometry3::translation(0.053, 0.005, 0.004)
}

fn perturbed(x: &Isometry3<f64>, j: usize, h: f64) -> Isometry3<f64> {
    let mut xi = Vector6::zeros();
    xi[j] = h;
    Isometry3::new(
        xi.fixed_rows::<3>(3).into_owned(),
        xi.fixed_rows::<3>(0).into_owned(),
    ) * x
}

/// Central-difference check of every site's stiffness at pose `x`.
///
/// Error measure: the worst norm-wise relative error over the sites, with
/// moments and rotations scaled by L = 20 mm (the lever of the knee contacts
/// about the femoral origin) so that all blocks are in N/m:
/// max |S (K_fd - K) S| / max |S K S|, S = diag(1/L, 1/L, 1/L, 1, 1, 1).
///
/// Step: 1e-9 m and 1e-9 m / L rad; round-off (coordinates near 0.05 m,
/// depths near 1e-4 m) stays below 1e-8 at this step.
///
/// Why two differences: the contact force is exactly minus the gradient of
/// the energy, and the energy of a faceted target has a kink wherever a hit
/// point crosses a target edge (the depth gradient turns with the face
/// normal). So the force itself jumps there, by p A times the dihedral
/// angle (about 0.05 N for one triangle), and a difference that straddles
/// such a crossing sees that jump divided by 2h: no step is small enough,
/// since the chance of a crossing shrinks like h while its error grows like
/// 1/h (with the seed below, 2 of the 132 tibiofemoral differences crossed
/// an edge, and the error there was of order 1). The analytic stiffness is the derivative on the
/// smooth branch, so (1) every pose is checked against differences of
/// `evaluate_on_faces` with the faces of the base evaluation, and (2) every
/// direction whose +h and -h searches found exactly the base faces is also
/// checked against differences of the full `evaluate`. Returns (error of
/// 1, error of 2, directions skipped in 2, fewest triangles in a site).
fn check_pose(pair: &ContactPair, x: &Isometry3<f64>) -> (f64, f64, usize, usize) {
    const L: f64 = 0.02;
    const H: f64 = 1e-9;
    let mut scratch = pair.scratch();
    let base = pair.evaluate(&mut scratch, x, true);
    let faces = scratch.triangle_contacts().to_vec();
    let key = |c: &[genu_tissue::TriangleContact]| -> Vec<(u32, u32)> {
        c.iter()
            .map(|t| (t.casting_triangle, t.target_triangle))
            .collect()
    };
    let base_key = key(&faces);
    let n_sites = base.sites.len();
    let mut frozen = vec![Matrix6::zeros(); n_sites];
    let mut full = vec![Matrix6::zeros(); n_sites];
    let mut clean = [true; 6];
    for j in 0..6 {
        let step = if j < 3 { H / L } else { H };
        let (xp, xm) = (perturbed(x, j, step), perturbed(x, j, -step));
        let p = pair.evaluate(&mut scratch, &xp, false);
        clean[j] &= key(scratch.triangle_contacts()) == base_key;
        let m = pair.evaluate(&mut scratch, &xm, false);
        clean[j] &= key(scratch.triangle_contacts()) == base_key;
        let pf = pair.evaluate_on_faces(&mut scratch, &xp, &faces, false);
        let mf = pair.evaluate_on_faces(&mut scratch, &xm, &faces, false);
        for s in 0..n_sites {
            full[s].set_column(j, &((p.sites[s].wrench - m.sites[s].wrench) / (2.0 * step)));
            frozen[s].set_column(
                j,
                &((pf.sites[s].wrench - mf.sites[s].wrench) / (2.0 * step)),
            );
        }
    }
    let mut scale = Matrix6::identity();
    for i in 0..3 {
        scale[(i, i)] = 1.0 / L;
    }
    let (mut e_frozen, mut e_full) = (0.0f64, 0.0f64);
    let mut min_n = usize::MAX;
    for (s, site) in base.sites.iter().enumerate() {
        let k = scale * site.stiffness * scale;
        let denom = k.abs().max();
        e_frozen = e_frozen.max((k - scale * frozen[s] * scale).abs().max() / denom);
        let diff = k - scale * full[s] * scale;
        for j in (0..6).filter(|&j| clean[j]) {
            e_full = e_full.max(diff.column(j).abs().max() / denom);
        }
        min_n = min_n.min(site.triangles_in_contact);
    }
    (
        e_frozen,
        e_full,
        clean.iter().filter(|c| !**c).count(),
        min_n,
    )
}

fn random_poses(
    rng: &mut ChaCha8Rng,
    centre: &Isometry3<f64>,
    push: Vector3<f64>,
    n: usize,
) -> Vec<Isometry3<f64>> {
    (0..n)
        .map(|_| {
            let mut u = || rng.random_range(-1.0..1.0);
            let t = push * (0.6 + 0.4 * u()) + Vector3::new(u(), u(), u()) * 3e-4;
            let r = Vector3::new(u(), u(), u()) * 1f64.to_radians();
            Isometry3::new(t, r) * centre
        })
        .collect()
}

/// Both force directions: along the target normal (the energy's gradient)
/// and along the casting normal (continuous across target edges, FDK's).
#[test]
fn analytic_stiffness_matches_central_differences_on_lenhart_sites() {
    for direction in [
        genu_tissue::ForceDirection::TargetNormal,
        genu_tissue::ForceDirection::CastingNormal,
    ] {
        stiffness_check(direction, None);
    }
}

/// The smooth target surface (support radius 3 mm, as the knee uses it):
/// the same check, where the full differences have no face edges to cross.
#[test]
fn smooth_surface_stiffness_matches_central_differences_on_lenhart_sites() {
    stiffness_check(genu_tissue::ForceDirection::TargetNormal, Some(3e-3));
}

fn stiffness_check(direction: genu_tissue::ForceDirection, smoothing: Option<f64>) {
    let mut k = knee_with(smoothing);
    for p in [&mut k.tf, &mut k.pf, &mut k.pb] {
        p.set_force_direction(direction);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let cases: [(&str, &mut ContactPair, Isometry3<f64>, Vector3<f64>); 3] = [
        // Tibia pushed proximally into the femur by 0.2-0.5 mm.
        (
            "tibiofemoral",
            &mut k.tf,
            Isometry3::identity(),
            Vector3::new(0.0, 5e-4, 0.0),
        ),
        // Patella pushed posteriorly into the trochlea.
        (
            "patellofemoral",
            &mut k.pf,
            patella_default(),
            Vector3::new(-7e-4, 0.0, 0.0),
        ),
        // Deep enough for the patellar cartilage to reach the femoral bone.
        (
            "patella on bone",
            &mut k.pb,
            Isometry3::translation(-3.2e-3, 0.0, 0.0) * patella_default(),
            Vector3::new(-3e-4, 0.0, 0.0),
        ),
    ];
    for (name, pair, centre, push) in cases {
        let poses = random_poses(&mut rng, &centre, push, 22);
        let (mut worst, mut worst_full, mut skipped) = (0.0f64, 0.0f64, 0);
        for (i, x) in poses.iter().enumerate() {
            let (err, err_full, skip, n) = check_pose(pair, x);
            assert!(n > 0, "{name} pose {i}: a site is out of contact");
            assert!(
                err < 1e-5,
                "{name} pose {i}: relative stiffness error {err:.2e}"
            );
            assert!(
                err_full < 1e-5,
                "{name} pose {i}: error against full evaluation {err_full:.2e}"
            );
            worst = worst.max(err);
            worst_full = worst_full.max(err_full);
            skipped += skip;
        }
        // Most directions must be free of edge crossings for check 2 to mean
        // anything.
        assert!(
            skipped * 4 < poses.len() * 6,
            "{name}: {skipped} directions crossed edges"
        );
        eprintln!(
            "{direction:?} (smoothing {smoothing:?}) {name}: {} poses in contact, worst relative stiffness error {worst:.2e} (smooth branch), {worst_full:.2e} (full search, {} of {} directions free of edge crossings)",
            poses.len(), poses.len() * 6 - skipped, poses.len() * 6
        );
    }
}

/// Tibial cartilage thickness from its bone, and the Bei-Fregly layer law
/// with that per-triangle thickness (Lenhart: E = 5 MPa, nu = 0.45).
#[test]
fn layer_law_with_measured_thickness() {
    let tib = load("tibia-cartilage");
    let tib_bone = load("tibia-bone");
    let fem = load("femur-cartilage");
    let h = genu_tissue::thickness_along_normals(&tib, &tib_bone, 6e-3);
    let mut found: Vec<f64> = h.iter().flatten().copied().collect();
    found.sort_by(f64::total_cmp);
    let coverage = found.len() as f64 / h.len() as f64;
    let median = found[found.len() / 2];
    eprintln!(
        "tibial cartilage thickness: {:.0}% of triangles over bone, median {:.2} mm, 5-95% {:.2}..{:.2} mm",
        100.0 * coverage,
        median * 1e3,
        found[found.len() / 20] * 1e3,
        found[found.len() * 19 / 20] * 1e3
    );
    // An articular sheet over its bone: nearly every triangle sees the bone,
    // at a thickness typical of tibial cartilage.
    assert!(coverage > 0.9, "coverage {coverage}");
    assert!((1e-3..4e-3).contains(&median), "median {median}");
    // Where no bone is found (the rim) the median stands in.
    let thickness: Vec<f64> = h.iter().map(|h| h.unwrap_or(median).max(2e-4)).collect();
    let law = PressureLaw::LayerPerTriangle {
        bulk_modulus: PressureLaw::layer_bulk_modulus(
            PressureLaw::LENHART_YOUNG,
            PressureLaw::LENHART_POISSON,
        ),
        thickness,
    };
    let mut tf = ContactPair::new("tf", tib, fem, &law, ContactOptions::default()).unwrap();
    tf.split_by_plane(
        &Point3::origin(),
        &Vector3::z(),
        ["tf_medial", "tf_lateral"],
    );
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for (i, x) in random_poses(
        &mut rng,
        &Isometry3::identity(),
        Vector3::new(0.0, 5e-4, 0.0),
        5,
    )
    .iter()
    .enumerate()
    {
        let (err, err_full, _, n) = check_pose(&tf, x);
        assert!(
            n > 0 && err < 1e-5 && err_full < 1e-5,
            "pose {i}: {err:.2e} {err_full:.2e}"
        );
    }
    let r = tf.evaluate(
        &mut tf.scratch(),
        &Isometry3::translation(0.0, 3e-4, 0.0),
        false,
    );
    for s in &r.sites {
        eprintln!(
            "layer law, tibia 0.3 mm up: {} force {:.0} N, area {:.0} mm^2, peak {:.2} MPa, mean {:.2} MPa",
            s.name, s.force().norm(), s.contact_area * 1e6, s.peak_pressure * 1e-6, s.mean_pressure * 1e-6
        );
    }
}

/// The frames agree with the data's provenance: with femur_distal_r and
/// tibia_proximal_r coincident (the knee_r joint's frames at zero
/// coordinates), the closest pair of femoral and tibial cartilage vertices is
/// 0.06 mm apart. The surfaces then already overlap slightly (the elastic
/// foundation finds a few tenths of a millimetre of penetration on both
/// plateaus), which a vertex-to-vertex gap does not show.
#[test]
fn default_pose_vertex_gap_matches_provenance() {
    let fem = read_stl(&geometry("femur-cartilage")).unwrap();
    let tib = read_stl(&geometry("tibia-cartilage")).unwrap();
    let mut best = f64::INFINITY;
    for p in &tib.vertices {
        for q in &fem.vertices {
            best = best.min((p - q).norm_squared());
        }
    }
    let gap = best.sqrt();
    eprintln!(
        "closest femoral-tibial cartilage vertex gap at the default pose: {:.4} mm",
        gap * 1e3
    );
    assert!((gap - 6e-5).abs() < 5e-6, "gap {gap}");
    let k = knee();
    let r =
        k.tf.evaluate(&mut k.tf.scratch(), &Isometry3::identity(), false);
    assert!(r.sites.iter().all(|s| s.triangles_in_contact > 0));
}

/// On the knee too the wrench is minus the energy gradient (on the smooth
/// branch through the base faces). It is compared with the OpenSim-JAM-style
/// sum of p A n at the casting centroids (not the gradient of any energy):
/// they differ by at most sum p A tan(theta). At these poses that is about
/// 0.1% at the tibiofemoral sites (surfaces about 6 deg apart) and about 4%
/// at the patellofemoral site (11-14 deg: the default patella pose does not
/// seat the patella conformingly in the trochlea).
#[test]
fn knee_wrench_is_energy_gradient_and_bounded_against_centroid_forces() {
    let mut k = knee();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    const L: f64 = 0.02;
    for (pair, centre, push) in [
        (
            &mut k.tf,
            Isometry3::identity(),
            Vector3::new(0.0, 5e-4, 0.0),
        ),
        (&mut k.pf, patella_default(), Vector3::new(-7e-4, 0.0, 0.0)),
    ] {
        for x in random_poses(&mut rng, &centre, push, 5) {
            let mut scratch = pair.scratch();
            let r = pair.evaluate(&mut scratch, &x, false);
            let faces = scratch.triangle_contacts().to_vec();
            let q = r.total_wrench();
            let scale = q
                .fixed_rows::<3>(3)
                .norm()
                .max(q.fixed_rows::<3>(0).norm() / L);
            for j in 0..6 {
                let step = if j < 3 { 1e-9 / L } else { 1e-9 };
                let ep = pair
                    .evaluate_on_faces(&mut scratch, &perturbed(&x, j, step), &faces, false)
                    .total_energy();
                let em = pair
                    .evaluate_on_faces(&mut scratch, &perturbed(&x, j, -step), &faces, false)
                    .total_energy();
                let g = -(ep - em) / (2.0 * step);
                let unit = if j < 3 { L } else { 1.0 };
                assert!(
                    (g - q[j]).abs() / unit < 1e-6 * scale,
                    "component {j}: {g} vs {}",
                    q[j]
                );
            }
            // Centroid forces -p A n (n the casting normal in the target
            // frame). Per triangle the two forces differ by p A tan(theta),
            // theta the angle between -n and the target face normal m, so
            // the sums differ by at most sum p A tan(theta).
            let casting = pair.casting();
            let target = pair.target();
            let (mut f_centroid, mut bound, mut angle, mut load) =
                (Vector3::zeros(), 0.0, 0.0, 0.0);
            for t in &faces {
                let i = t.casting_triangle as usize;
                let n = x.rotation * casting.normals()[i];
                let m = target.normals()[t.target_triangle as usize];
                let pa = t.pressure * casting.areas()[i];
                let theta = (-n.dot(&m)).clamp(-1.0, 1.0).acos();
                f_centroid -= pa * n;
                bound += pa * theta.tan();
                angle += pa * theta;
                load += pa;
            }
            let f = q.fixed_rows::<3>(3).into_owned();
            let diff = (f - f_centroid).norm();
            eprintln!(
                "{}: |F| {:.1} N, centroid-force sum differs by {:.2}% (load-weighted angle between the surfaces {:.1} deg)",
                pair.site_names().join("+"),
                f.norm(),
                100.0 * diff / f.norm(),
                (angle / load).to_degrees()
            );
            assert!(diff <= bound * (1.0 + 1e-9), "{diff} > {bound}");
        }
    }
}

/// The model file's contact pairs: the Lenhart knee's four sites, the
/// tibial pair split by the ML plane the model states (the medial site's
/// centre of pressure medial, the lateral one's lateral), and the two
/// halves carrying what the unsplit pair carries.
#[test]
fn model_contact_pairs_and_their_split() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models/lenhart2015");
    let mut model = genu_model::format::load(&dir).unwrap();
    let mesh = |f: &str| genu_model::format::load_mesh(&dir, f).map_err(|e| e.to_string());
    let split = genu_tissue::ModelContact::new(&model, mesh, &ContactOptions::default()).unwrap();
    assert_eq!(
        split.site_names(),
        ["tf_medial", "tf_lateral", "pf_contact", "patella_bone"]
    );
    model.contact_pairs[0].split = None;
    let whole = genu_tissue::ModelContact::new(&model, mesh, &ContactOptions::default()).unwrap();
    assert_eq!(whole.site_names()[0], "tf_contact");
    let x_t = Isometry3::new(Vector3::new(1e-4, 3e-4, 0.0), Vector3::new(0.0, 0.01, 0.0));
    let halves = split.pairs[0]
        .pair
        .evaluate(&mut split.workspace().pairs[0], &x_t, true);
    let one = whole.pairs[0]
        .pair
        .evaluate(&mut whole.workspace().pairs[0], &x_t, true);
    let (m, l) = (&halves.sites[0], &halves.sites[1]);
    assert!(m.triangles_in_contact > 0 && l.triangles_in_contact > 0);
    assert!(
        m.centre_of_pressure.unwrap().z < 0.0,
        "medial COP {:?}",
        m.centre_of_pressure
    );
    assert!(
        l.centre_of_pressure.unwrap().z > 0.0,
        "lateral COP {:?}",
        l.centre_of_pressure
    );
    let sum = m.wrench + l.wrench;
    let rel = (sum - one.sites[0].wrench).norm() / one.sites[0].wrench.norm();
    eprintln!("split sum vs unsplit pair: relative difference {rel:.2e}");
    assert!(rel < 1e-12, "{rel}");
    assert_eq!(
        m.triangles_in_contact + l.triangles_in_contact,
        one.sites[0].triangles_in_contact
    );
}

/// The laws the model files state, on the Lenhart meshes: the stiffness of
/// the tibiofemoral and patellofemoral pairs against central differences,
/// with the smooth target of support radius 3 mm, for the reference's law
/// (models/lenhart2015_jam: linear, lumped, 3 mm) and the Lenhart .osim's
/// (nonlinear, per mesh, variable thickness of both cartilages, the
/// femoral one as a smooth field on the target's surface).
#[test]
fn model_file_laws_stiffness_matches_central_differences() {
    use genu_model::{ContactFormulation, ContactLayers, MissedThickness};
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../models");
    for (name, osim_law) in [("lenhart2015_jam", false), ("lenhart2015", true)] {
        let dir = root.join(name);
        let mut model = genu_model::format::load(&dir).unwrap();
        if osim_law {
            for p in &mut model.contact_pairs {
                p.formulation = ContactFormulation::Nonlinear;
                p.layers = ContactLayers::PerMesh;
            }
            for m in &mut model.contact_meshes {
                m.missed_thickness = MissedThickness::MinThickness;
            }
        }
        let mesh = |f: &str| genu_model::format::load_mesh(&dir, f).map_err(|e| e.to_string());
        let options = ContactOptions {
            smoothing: Some(3e-3),
            ..ContactOptions::default()
        };
        let contact = genu_tissue::ModelContact::new(&model, mesh, &options).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for (k, centre, push) in [
            (0, Isometry3::identity(), Vector3::new(0.0, 5e-4, 0.0)),
            (1, patella_default(), Vector3::new(-7e-4, 0.0, 0.0)),
        ] {
            let pair = &contact.pairs[k].pair;
            let mut worst = 0.0f64;
            for (i, x) in random_poses(&mut rng, &centre, push, 6).iter().enumerate() {
                let (err, err_full, _, n) = check_pose(pair, x);
                assert!(n > 0, "{name} pair {k} pose {i}: a site is out of contact");
                assert!(
                    err < 1e-5 && err_full < 1e-5,
                    "{name} pair {k} pose {i}: {err:.2e}, {err_full:.2e}"
                );
                worst = worst.max(err).max(err_full);
            }
            eprintln!("{name} (osim law {osim_law}), pair {k}: worst relative stiffness error {worst:.2e}");
        }
    }
}
