//! Which coordinates a muscle can act on, and the layouts the pipeline uses.

use genu_model::{BodyId, CoordId, JointKind, Model};

use crate::assembly::{Layout, Reserve};

/// The joints on the tree path between two bodies.
fn joints_between(model: &Model, a: BodyId, b: BodyId) -> Vec<usize> {
    let ancestors = |mut x: BodyId| {
        let mut v = vec![x];
        while let Some(p) = model.index.parent_of_body[x] {
            v.push(p);
            x = p;
        }
        v
    };
    let (pa, pb) = (ancestors(a), ancestors(b));
    let common = pa.iter().find(|x| pb.contains(x)).copied().unwrap_or(0);
    let below = |v: &Vec<BodyId>| {
        v.iter()
            .take_while(|&&x| x != common)
            .copied()
            .collect::<Vec<_>>()
    };
    below(&pa)
        .into_iter()
        .chain(below(&pb))
        .filter_map(|x| model.index.joint_of_body[x])
        .collect()
}

/// The coordinates of a joint (each once).
pub fn joint_coordinates(model: &Model, joint: usize) -> Vec<CoordId> {
    let mut out = Vec::new();
    if let JointKind::Custom { axes } = &model.joints[joint].kind {
        for c in axes.iter().filter_map(|a| a.coord_id) {
            if !out.contains(&c) {
                out.push(c);
            }
        }
    }
    out
}

/// Coordinates whose joints lie between the bodies of a muscle's path points,
/// in model order: the coordinates the muscle can have a moment arm about
/// (wrap surfaces only redirect the path between those bodies).
pub fn spanned_coordinates(model: &Model, muscle: usize) -> Vec<CoordId> {
    let pts = &model.muscles[muscle].path.points;
    let mut joints = Vec::new();
    for w in pts.windows(2) {
        joints.extend(joints_between(model, w[0].body_id, w[1].body_id));
    }
    let mut coords: Vec<CoordId> = joints
        .into_iter()
        .flat_map(|j| joint_coordinates(model, j))
        .collect();
    coords.sort_unstable();
    coords.dedup();
    coords
}

/// The layout of the revolute-knee recruitment (`genu recruit`): every
/// coordinate some muscle spans is an equation, plus the six root (pelvis)
/// coordinates; the root coordinates and the `held` ones (the knee's
/// secondary and the patellofemoral coordinates) carry free reactions;
/// `reserves` add priced actuators. All model muscles are columns.
pub fn layout_with_held(
    model: &Model,
    root: &[CoordId],
    held: &[CoordId],
    reserves: Vec<Reserve>,
) -> Layout {
    let mut eq: Vec<CoordId> = (0..model.muscles.len())
        .flat_map(|m| spanned_coordinates(model, m))
        .collect();
    eq.extend_from_slice(root);
    eq.extend_from_slice(held);
    eq.sort_unstable();
    eq.dedup();
    let mut free: Vec<CoordId> = root.iter().chain(held).copied().collect();
    free.sort_unstable();
    free.dedup();
    Layout {
        equations: eq,
        muscles: (0..model.muscles.len()).collect(),
        free,
        reserves,
        couplings: vec![],
    }
}
