//! Statics of a rigid-body network by the Davies cut-set method.
//!
//! The mechanism is an *action graph*: bodies are nodes, every coupling
//! (joint, link end, external load, actuator) is a directed edge carrying one
//! or more unit actions (unit wrenches of dimension `lambda`: 3 in the plane
//! as `(m_z, f_x, f_y)`, 6 in space as `(m, f)`, all about one common origin).
//! The magnitude of action `j` on edge `from -> to` is the wrench exerted by
//! `from` on `to`.
//!
//! Davies' law: for every cut of the graph the actions crossing it are in
//! equilibrium. The `n - 1` fundamental cut-sets of a spanning tree give the
//! cut-set matrix `Q` (cuts x edges, entries -1/0/+1); stacking `Q[i, e]`
//! times the unit wrenches of edge `e` gives the unit network action matrix
//! `A_N` (lambda (n-1) x C). Then `A_N psi = 0`. With the primary (known)
//! actions `psi_P` moved to the right, the secondary actions solve
//! `A_NS psi_S = -A_NP psi_P`. The fundamental cuts are not the free-body
//! diagrams of single bodies (those are node cuts), which is what makes an
//! independent Newton-Euler check meaningful.

use crate::{MechError, Result};
use nalgebra::{DMatrix, DVector};

/// One directed coupling of the action graph and its unit actions.
#[derive(Debug, Clone)]
pub struct Coupling {
    /// Name shown in tables (e.g. "a", "load").
    pub name: String,
    /// Body the coupling acts from.
    pub from: usize,
    /// Body it acts on.
    pub to: usize,
    /// Unit wrenches (each of length `lambda`) of the actions of this coupling.
    pub actions: Vec<DVector<f64>>,
}

/// Bodies `0..bodies` and their couplings; `lambda` is the wrench dimension.
#[derive(Debug, Clone)]
pub struct ActionGraph {
    /// Number of bodies.
    pub bodies: usize,
    /// Wrench dimension: 3 for a planar network, 6 for a spatial one.
    pub lambda: usize,
    /// The couplings, in graph order.
    pub couplings: Vec<Coupling>,
}

/// The solution: every action magnitude in graph order (coupling by coupling,
/// action by action), with the matrices it came from.
#[derive(Debug, Clone)]
pub struct Solution {
    /// Action magnitudes (N or N m, as the unit actions), coupling by coupling.
    pub actions: Vec<f64>,
    /// Fundamental cut-set matrix (cuts x couplings).
    pub cutset: DMatrix<f64>,
    /// Unit network action matrix (lambda cuts x actions).
    pub network: DMatrix<f64>,
    /// Largest |A_N psi| component: the cut equilibrium residual.
    pub residual: f64,
}

impl ActionGraph {
    /// Total number of actions C.
    pub fn action_count(&self) -> usize {
        self.couplings.iter().map(|c| c.actions.len()).sum()
    }

    /// Index of action `k` of the coupling called `name` in the global order.
    pub fn action_index(&self, name: &str, k: usize) -> Option<usize> {
        let mut base = 0;
        for c in &self.couplings {
            if c.name == name {
                return (k < c.actions.len()).then_some(base + k);
            }
            base += c.actions.len();
        }
        None
    }

    fn check(&self) -> Result<()> {
        if self.bodies < 2 {
            return Err(MechError::Graph("need at least two bodies".into()));
        }
        for c in &self.couplings {
            if c.from >= self.bodies || c.to >= self.bodies || c.from == c.to {
                return Err(MechError::Graph(format!(
                    "coupling {} joins {} -> {} (bodies 0..{})",
                    c.name, c.from, c.to, self.bodies
                )));
            }
            if let Some(a) = c.actions.iter().find(|a| a.len() != self.lambda) {
                return Err(MechError::Graph(format!(
                    "coupling {}: action of dimension {} (lambda {})",
                    c.name,
                    a.len(),
                    self.lambda
                )));
            }
        }
        Ok(())
    }

    /// Fundamental cut-set matrix from a breadth-first spanning tree rooted
    /// at body 0. Row `i` is the cut of tree branch `i` (in the order the
    /// tree found them); entry +1 for a coupling pointing into the side the
    /// branch cuts off from the root, -1 for one pointing out of it, so each
    /// row is the equilibrium of that side (a sum of its bodies' node cuts).
    pub fn cutset_matrix(&self) -> Result<DMatrix<f64>> {
        self.check()?;
        let n = self.bodies;
        let e = self.couplings.len();
        // BFS spanning tree.
        let mut parent_edge = vec![usize::MAX; n];
        let mut seen = vec![false; n];
        let mut order = vec![0usize];
        seen[0] = true;
        let mut head = 0;
        while head < order.len() {
            let u = order[head];
            head += 1;
            for (k, c) in self.couplings.iter().enumerate() {
                let v = if c.from == u {
                    c.to
                } else if c.to == u {
                    c.from
                } else {
                    continue;
                };
                if !seen[v] {
                    seen[v] = true;
                    parent_edge[v] = k;
                    order.push(v);
                }
            }
        }
        if order.len() != n {
            return Err(MechError::Graph(format!(
                "action graph is not connected ({} of {} bodies reachable)",
                order.len(),
                n
            )));
        }
        let mut q = DMatrix::zeros(n - 1, e);
        for (row, &v) in order.iter().skip(1).enumerate() {
            // Side cut off by the branch into v: v and its tree descendants.
            let mut side = vec![false; n];
            side[v] = true;
            // `order` is BFS so parents come before children.
            for &w in order.iter() {
                if w != v && w != 0 {
                    let c = &self.couplings[parent_edge[w]];
                    let p = if c.to == w { c.from } else { c.to };
                    if side[p] {
                        side[w] = true;
                    }
                }
            }
            for (k, c) in self.couplings.iter().enumerate() {
                q[(row, k)] = match (side[c.from], side[c.to]) {
                    (false, true) => 1.0,
                    (true, false) => -1.0,
                    _ => 0.0,
                };
            }
        }
        Ok(q)
    }

    /// Unit network action matrix `A_N` (lambda (n-1) x C) from the cut-set matrix.
    pub fn network_matrix(&self, q: &DMatrix<f64>) -> DMatrix<f64> {
        let l = self.lambda;
        let mut a = DMatrix::zeros(l * q.nrows(), self.action_count());
        for i in 0..q.nrows() {
            let mut col = 0;
            for (k, c) in self.couplings.iter().enumerate() {
                for w in &c.actions {
                    for r in 0..l {
                        a[(i * l + r, col)] = q[(i, k)] * w[r];
                    }
                    col += 1;
                }
            }
        }
        a
    }
}

/// Solves the network given the primary actions `(global index, magnitude)`.
/// The secondary system must be square and regular: otherwise the network is
/// statically indeterminate or a mechanism under the given primaries, and
/// that is an error naming the counts.
pub fn solve(graph: &ActionGraph, primary: &[(usize, f64)]) -> Result<Solution> {
    let q = graph.cutset_matrix()?;
    let an = graph.network_matrix(&q);
    let c = an.ncols();
    let mut is_primary = vec![false; c];
    for &(j, _) in primary {
        if j >= c || is_primary[j] {
            return Err(MechError::Graph(format!(
                "primary action {j} out of range or repeated (C = {c})"
            )));
        }
        is_primary[j] = true;
    }
    let secondary: Vec<usize> = (0..c).filter(|&j| !is_primary[j]).collect();
    if secondary.len() != an.nrows() {
        return Err(MechError::Graph(format!(
            "{} secondary actions against {} cut equations: not statically determinate",
            secondary.len(),
            an.nrows()
        )));
    }
    let ans = DMatrix::from_fn(an.nrows(), secondary.len(), |r, k| an[(r, secondary[k])]);
    let mut rhs = DVector::zeros(an.nrows());
    for &(j, v) in primary {
        rhs -= an.column(j) * v;
    }
    let svd = ans.clone().svd(true, true);
    let smax = svd.singular_values.max();
    let smin = svd.singular_values.min();
    if !(smin > 1e-12 * smax.max(1.0)) {
        return Err(MechError::Singular {
            what: "secondary network matrix".into(),
            why: format!("singular values {smin:.3e} .. {smax:.3e}: the configuration is singular"),
        });
    }
    let lu = ans.lu();
    let xs = lu.solve(&rhs).ok_or_else(|| MechError::Singular {
        what: "secondary network matrix".into(),
        why: "LU failed".into(),
    })?;
    let mut psi = DVector::zeros(c);
    for &(j, v) in primary {
        psi[j] = v;
    }
    for (k, &j) in secondary.iter().enumerate() {
        psi[j] = xs[k];
    }
    let residual = (&an * &psi).amax();
    Ok(Solution {
        actions: psi.iter().copied().collect(),
        cutset: q,
        network: an,
        residual,
    })
}

/// Planar unit wrench `(m_z, f_x, f_y)` of a unit force along `dir` through `p`.
pub fn planar_force(p: [f64; 2], dir: [f64; 2]) -> DVector<f64> {
    DVector::from_vec(vec![p[0] * dir[1] - p[1] * dir[0], dir[0], dir[1]])
}

/// Planar unit pure moment about z.
pub fn planar_moment() -> DVector<f64> {
    DVector::from_vec(vec![1.0, 0.0, 0.0])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A beam on two supports (a plain statics problem, not the four-bar):
    /// body 0 ground, body 1 beam of length 2 with a pin at x=0 and a roller
    /// (vertical) at x=2, a known unit downward load at x=0.5.
    #[test]
    fn simply_supported_beam_reactions() {
        let g = ActionGraph {
            bodies: 2,
            lambda: 3,
            couplings: vec![
                Coupling {
                    name: "pin".into(),
                    from: 0,
                    to: 1,
                    actions: vec![
                        planar_force([0.0, 0.0], [1.0, 0.0]),
                        planar_force([0.0, 0.0], [0.0, 1.0]),
                    ],
                },
                Coupling {
                    name: "roller".into(),
                    from: 0,
                    to: 1,
                    actions: vec![planar_force([2.0, 0.0], [0.0, 1.0])],
                },
                Coupling {
                    name: "load".into(),
                    from: 0,
                    to: 1,
                    actions: vec![planar_force([0.5, 0.0], [0.0, -1.0])],
                },
            ],
        };
        let s = solve(&g, &[(3, 10.0)]).unwrap();
        // Lever rule: roller 10*0.5/2 = 2.5, pin 7.5, no horizontal reaction.
        assert!((s.actions[2] - 2.5).abs() < 1e-12, "{:?}", s.actions);
        assert!((s.actions[1] - 7.5).abs() < 1e-12);
        assert!(s.actions[0].abs() < 1e-12);
        assert!(s.residual < 1e-12);
    }

    #[test]
    fn cutset_rows_are_consistent_with_node_cuts() {
        // A triangle of three bodies: every fundamental cut must be a signed
        // sum of node cuts, so each column (edge) sums over the cut's side to
        // +-1 exactly when the edge crosses it; check the branch entries.
        let w = || vec![planar_moment()];
        let g = ActionGraph {
            bodies: 3,
            lambda: 3,
            couplings: vec![
                Coupling {
                    name: "01".into(),
                    from: 0,
                    to: 1,
                    actions: w(),
                },
                Coupling {
                    name: "12".into(),
                    from: 1,
                    to: 2,
                    actions: w(),
                },
                Coupling {
                    name: "20".into(),
                    from: 2,
                    to: 0,
                    actions: w(),
                },
            ],
        };
        let q = g.cutset_matrix().unwrap();
        assert_eq!(q.nrows(), 2);
        // BFS from 0 takes 01 (to body 1) and 20 (to body 2) as branches.
        assert_eq!(q[(0, 0)], 1.0);
        assert_eq!(q[(0, 1)], -1.0);
        assert_eq!(q[(0, 2)], 0.0);
        assert_eq!(q[(1, 2)], -1.0);
        assert_eq!(q[(1, 1)], 1.0);
    }

    /// Spatial use (lambda = 6): a body held by six struts to the ground
    /// under a known wrench. Every strut is a two-force member, so its force
    /// is one action along it; the strut forces must balance the wrench.
    #[test]
    fn six_strut_platform_balances_a_spatial_wrench() {
        let unit = |p: [f64; 3], d: [f64; 3]| {
            let p = nalgebra::Vector3::from(p);
            let d = nalgebra::Vector3::from(d).normalize();
            let m = p.cross(&d);
            DVector::from_vec(vec![m.x, m.y, m.z, d.x, d.y, d.z])
        };
        let struts = [
            ([1.0, 0.0, 0.0], [0.2, 0.5, 1.0]),
            ([0.0, 1.0, 0.0], [-0.4, 0.1, 1.0]),
            ([-1.0, 0.0, 0.0], [0.3, -0.6, 1.0]),
            ([0.0, -1.0, 0.0], [0.5, 0.2, 1.0]),
            ([0.5, 0.5, 0.0], [1.0, 0.0, 0.1]),
            ([-0.5, 0.5, 0.0], [0.0, 1.0, 0.2]),
        ];
        let mut couplings: Vec<Coupling> = struts
            .iter()
            .enumerate()
            .map(|(i, (p, d))| Coupling {
                name: format!("s{i}"),
                from: 0,
                to: 1,
                actions: vec![unit(*p, *d)],
            })
            .collect();
        let load = DVector::from_vec(vec![0.3, -0.2, 0.1, 1.0, 2.0, -5.0]);
        couplings.push(Coupling {
            name: "load".into(),
            from: 0,
            to: 1,
            actions: vec![load.clone()],
        });
        let g = ActionGraph {
            bodies: 2,
            lambda: 6,
            couplings,
        };
        let s = solve(&g, &[(6, 1.0)]).unwrap();
        let mut sum = load.clone();
        for ((p, d), f) in struts.iter().zip(&s.actions) {
            sum += unit(*p, *d) * *f;
        }
        assert!(sum.amax() < 1e-12, "{sum}");
        assert!(s.actions[..6].iter().any(|f| f.abs() > 0.1));
    }

    #[test]
    fn indeterminate_network_is_an_error() {
        let g = ActionGraph {
            bodies: 2,
            lambda: 3,
            couplings: vec![Coupling {
                name: "weld".into(),
                from: 0,
                to: 1,
                actions: vec![planar_moment(); 4],
            }],
        };
        assert!(matches!(solve(&g, &[]), Err(MechError::Graph(_))));
    }
}
