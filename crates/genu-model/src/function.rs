//! Coordinate functions of OpenSim joints and moving path points, with their
//! first and second derivatives (needed for Jacobians and their rates).

use serde::{Deserialize, Serialize};

/// A scalar function of one coordinate, as OpenSim's joint `TransformAxis`
/// and `MovingPathPoint` use them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Function {
    /// `value` whatever the coordinate.
    Constant {
        /// The constant value.
        value: f64,
    },
    /// `slope * x + intercept`.
    Linear {
        /// Slope (output unit per coordinate unit).
        slope: f64,
        /// Value at x = 0.
        intercept: f64,
    },
    /// OpenSim's SimmSpline: the Forsythe-Malcolm-Moler cubic spline (end
    /// third derivatives from divided differences), linear beyond the ends.
    SimmSpline {
        /// Knot abscissae (coordinate values), strictly increasing.
        x: Vec<f64>,
        /// Values at the knots.
        y: Vec<f64>,
        /// Per-interval coefficients, computed by [`Function::prepare`].
        #[serde(skip)]
        coefficients: SplineCoefficients,
    },
    /// Straight segments between the points, extended linearly with the end slopes.
    PiecewiseLinear {
        /// Knot abscissae, strictly increasing.
        x: Vec<f64>,
        /// Values at the knots.
        y: Vec<f64>,
    },
    /// `scale * function(x)`.
    Multiplier {
        /// The factor.
        scale: f64,
        /// The function scaled.
        function: Box<Function>,
    },
    /// Polynomial with coefficients in order of decreasing power (OpenSim's
    /// PolynomialFunction).
    Polynomial {
        /// Coefficients, highest power first.
        coefficients: Vec<f64>,
    },
}

/// Per-interval cubic coefficients: y = y_k + b dx + c dx^2 + d dx^3.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SplineCoefficients {
    b: Vec<f64>,
    c: Vec<f64>,
    d: Vec<f64>,
}

/// Why a function definition is unusable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FunctionError {
    /// The x and y lists differ in length.
    #[error("{kind}: x has {nx} values but y has {ny}")]
    MismatchedLengths {
        /// Function type (e.g. "SimmSpline").
        kind: &'static str,
        /// Number of x values.
        nx: usize,
        /// Number of y values.
        ny: usize,
    },
    /// Fewer points than the function type needs.
    #[error("{kind}: needs at least {min} points, has {n}")]
    TooFewPoints {
        /// Function type.
        kind: &'static str,
        /// Points needed.
        min: usize,
        /// Points given.
        n: usize,
    },
    /// The knot abscissae do not increase strictly.
    #[error("{kind}: x values must increase strictly (x[{index}] = {value})")]
    NotIncreasing {
        /// Function type.
        kind: &'static str,
        /// Index of the first x value not above its predecessor.
        index: usize,
        /// That x value.
        value: f64,
    },
    /// A polynomial without coefficients.
    #[error("polynomial has no coefficients")]
    EmptyPolynomial,
}

impl Function {
    /// A SimmSpline through the points, with its coefficients computed.
    pub fn simm_spline(x: Vec<f64>, y: Vec<f64>) -> Result<Function, FunctionError> {
        let mut f = Function::SimmSpline {
            x,
            y,
            coefficients: SplineCoefficients::default(),
        };
        f.prepare()?;
        Ok(f)
    }

    /// Checks the definition and computes derived data (spline coefficients).
    /// Called after construction and after deserialisation.
    pub fn prepare(&mut self) -> Result<(), FunctionError> {
        match self {
            Function::SimmSpline { x, y, coefficients } => {
                check_points("SimmSpline", x, y, 2)?;
                *coefficients = fmm_spline(x, y);
            }
            Function::PiecewiseLinear { x, y } => check_points("PiecewiseLinearFunction", x, y, 2)?,
            Function::Multiplier { function, .. } => function.prepare()?,
            Function::Polynomial { coefficients } if coefficients.is_empty() => {
                return Err(FunctionError::EmptyPolynomial)
            }
            _ => {}
        }
        Ok(())
    }

    /// Value, first and second derivative at `x`.
    pub fn eval(&self, x: f64) -> [f64; 3] {
        match self {
            Function::Constant { value } => [*value, 0.0, 0.0],
            Function::Linear { slope, intercept } => [slope * x + intercept, *slope, 0.0],
            Function::SimmSpline {
                x: xs,
                y: ys,
                coefficients: k,
            } => {
                let n = xs.len();
                if x < xs[0] {
                    return [ys[0] + (x - xs[0]) * k.b[0], k.b[0], 0.0];
                }
                if x > xs[n - 1] {
                    return [ys[n - 1] + (x - xs[n - 1]) * k.b[n - 1], k.b[n - 1], 0.0];
                }
                let i = interval(xs, x);
                let dx = x - xs[i];
                let (b, c, d) = (k.b[i], k.c[i], k.d[i]);
                [
                    ys[i] + dx * (b + dx * (c + dx * d)),
                    b + dx * (2.0 * c + 3.0 * d * dx),
                    2.0 * c + 6.0 * d * dx,
                ]
            }
            Function::PiecewiseLinear { x: xs, y: ys } => {
                let n = xs.len();
                let i = if x < xs[0] {
                    0
                } else if x >= xs[n - 1] {
                    n - 2
                } else {
                    interval(xs, x).min(n - 2)
                };
                let slope = (ys[i + 1] - ys[i]) / (xs[i + 1] - xs[i]);
                [ys[i] + slope * (x - xs[i]), slope, 0.0]
            }
            Function::Multiplier { scale, function } => {
                let [v, d1, d2] = function.eval(x);
                [scale * v, scale * d1, scale * d2]
            }
            Function::Polynomial { coefficients } => {
                // Horner's scheme for the value and both derivatives.
                let (mut v, mut d1, mut d2) = (0.0, 0.0, 0.0);
                for &a in coefficients {
                    d2 = d2 * x + 2.0 * d1;
                    d1 = d1 * x + v;
                    v = v * x + a;
                }
                [v, d1, d2]
            }
        }
    }

    /// True when the function does not depend on its argument.
    pub fn is_constant(&self) -> bool {
        match self {
            Function::Constant { .. } => true,
            Function::Linear { slope, .. } => *slope == 0.0,
            Function::Multiplier { scale, function } => *scale == 0.0 || function.is_constant(),
            Function::Polynomial { coefficients } => coefficients.len() <= 1,
            _ => false,
        }
    }
}

fn check_points(kind: &'static str, x: &[f64], y: &[f64], min: usize) -> Result<(), FunctionError> {
    if x.len() != y.len() {
        return Err(FunctionError::MismatchedLengths {
            kind,
            nx: x.len(),
            ny: y.len(),
        });
    }
    if x.len() < min {
        return Err(FunctionError::TooFewPoints {
            kind,
            min,
            n: x.len(),
        });
    }
    for i in 1..x.len() {
        if !(x[i] > x[i - 1]) {
            return Err(FunctionError::NotIncreasing {
                kind,
                index: i,
                value: x[i],
            });
        }
    }
    Ok(())
}

/// Index k with xs[k] <= x < xs[k+1] (the last interval for x == xs[n-1]).
fn interval(xs: &[f64], x: f64) -> usize {
    let n = xs.len();
    match xs.binary_search_by(|v| v.partial_cmp(&x).unwrap_or(std::cmp::Ordering::Less)) {
        Ok(i) => i.min(n - 1),
        Err(i) => i.saturating_sub(1).min(n - 1),
    }
}

/// The Forsythe-Malcolm-Moler spline (Computer Methods for Mathematical
/// Computations, 1977), which SIMM and OpenSim's SimmSpline use: the end
/// conditions match the third derivative of the cubic through the first (last)
/// four points; with three points the end third derivatives are zero.
fn fmm_spline(x: &[f64], y: &[f64]) -> SplineCoefficients {
    let n = x.len();
    let (mut b, mut c, mut d) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    if n == 2 {
        let s = (y[1] - y[0]) / (x[1] - x[0]);
        return SplineCoefficients {
            b: vec![s, s],
            c,
            d,
        };
    }
    let nm1 = n - 1;
    // Tridiagonal system: b diagonal, d off-diagonal, c right-hand side.
    d[0] = x[1] - x[0];
    c[1] = (y[1] - y[0]) / d[0];
    for i in 1..nm1 {
        d[i] = x[i + 1] - x[i];
        b[i] = 2.0 * (d[i - 1] + d[i]);
        c[i + 1] = (y[i + 1] - y[i]) / d[i];
        c[i] = c[i + 1] - c[i];
    }
    b[0] = -d[0];
    b[nm1] = -d[n - 2];
    c[0] = 0.0;
    c[nm1] = 0.0;
    if n > 3 {
        c[0] = c[2] / (x[3] - x[1]) - c[1] / (x[2] - x[0]);
        c[nm1] = c[n - 2] / (x[nm1] - x[n - 3]) - c[n - 3] / (x[n - 2] - x[n - 4]);
        c[0] = c[0] * d[0] * d[0] / (x[3] - x[0]);
        c[nm1] = -c[nm1] * d[n - 2] * d[n - 2] / (x[nm1] - x[n - 4]);
    }
    for i in 1..n {
        let t = d[i - 1] / b[i - 1];
        b[i] -= t * d[i - 1];
        c[i] -= t * c[i - 1];
    }
    c[nm1] /= b[nm1];
    for i in (0..nm1).rev() {
        c[i] = (c[i] - d[i] * c[i + 1]) / b[i];
    }
    b[nm1] = (y[nm1] - y[n - 2]) / d[n - 2] + d[n - 2] * (c[n - 2] + 2.0 * c[nm1]);
    for i in 0..nm1 {
        b[i] = (y[i + 1] - y[i]) / d[i] - d[i] * (c[i + 1] + 2.0 * c[i]);
        d[i] = (c[i + 1] - c[i]) / d[i];
        c[i] *= 3.0;
    }
    c[nm1] *= 3.0;
    d[nm1] = d[n - 2];
    SplineCoefficients { b, c, d }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values printed by OpenSim 4.6 (`opensim.SimmSpline`, calcValue and
    /// calcDerivative) for the left knee's translation spline of the Lenhart model.
    #[test]
    // The knots as the model file prints them (6 digits), not constants.
    #[allow(clippy::approx_constant)]
    fn simm_spline_matches_opensim() {
        let x = vec![
            -0.174533, 0.0, 0.174533, 0.349066, 0.523599, 0.698132, 0.872665, 1.0472, 1.22173,
            1.39626, 1.5708, 1.74533, 1.91986, 2.0944,
        ];
        let y = vec![
            0.00498946,
            0.0,
            -0.00605681,
            -0.0127056,
            -0.0193932,
            -0.025694,
            -0.0313393,
            -0.0362355,
            -0.0404783,
            -0.044365,
            -0.0484046,
            -0.0533308,
            -0.0601155,
            -0.0699935,
        ];
        let f = Function::simm_spline(x, y).unwrap();
        let reference = [
            (-0.5, 0.01300852023659681, -0.024638627684517356, 0.0),
            (
                -0.1,
                0.0030191034889204167,
                -0.02815064554180089,
                -0.04378820959398423,
            ),
            (
                0.05,
                -0.0016459536222672576,
                -0.033721237586006744,
                -0.03070643761158148,
            ),
            (
                0.3,
                -0.010809320628615528,
                -0.03855018722437418,
                -0.005861876267992887,
            ),
            (
                1.0,
                -0.03498309293630989,
                -0.027079404098263152,
                0.023385031749432333,
            ),
            (
                2.0,
                -0.06419090727726005,
                -0.05543456677968913,
                -0.12052537482121907,
            ),
            (2.5, -0.09751203979044495, -0.06784649849715221, 0.0),
        ];
        for (t, v, d1, d2) in reference {
            let [fv, f1, f2] = f.eval(t);
            assert!((fv - v).abs() < 1e-14, "value at {t}: {fv} vs {v}");
            assert!((f1 - d1).abs() < 1e-12, "slope at {t}: {f1} vs {d1}");
            assert!((f2 - d2).abs() < 1e-10, "curvature at {t}: {f2} vs {d2}");
        }
        let g = Function::simm_spline(vec![0.0, 1.0, 2.0], vec![0.0, 2.0, 1.0]).unwrap();
        for (t, v) in [(-1.0, -3.5), (0.5, 1.375), (1.5, 1.875), (3.0, -1.5)] {
            assert!(
                (g.eval(t)[0] - v).abs() < 1e-14,
                "three-point spline at {t}"
            );
        }
    }

    /// OpenSim 4.6 PiecewiseLinearFunction through (0,0),(1,2),(2,1),(4,3).
    #[test]
    fn piecewise_linear_matches_opensim() {
        let f = Function::PiecewiseLinear {
            x: vec![0.0, 1.0, 2.0, 4.0],
            y: vec![0.0, 2.0, 1.0, 3.0],
        };
        for (t, v, d) in [
            (-1.0, -2.0, 2.0),
            (0.5, 1.0, 2.0),
            (1.5, 1.5, -1.0),
            (3.0, 2.0, 1.0),
            (5.0, 4.0, 1.0),
        ] {
            let [fv, f1, _] = f.eval(t);
            assert_eq!((fv, f1), (v, d), "at {t}");
        }
    }

    #[test]
    fn derivatives_agree_with_finite_differences() {
        let fs = [
            Function::simm_spline(
                vec![0.0, 0.3, 0.7, 1.0, 1.6],
                vec![0.1, -0.2, 0.4, 0.0, 0.3],
            )
            .unwrap(),
            Function::Polynomial {
                coefficients: vec![0.5, -1.0, 2.0, 3.0],
            },
            Function::Multiplier {
                scale: 1.7,
                function: Box::new(Function::Linear {
                    slope: -2.0,
                    intercept: 0.1,
                }),
            },
        ];
        let h = 1e-6;
        for f in &fs {
            for &x in &[0.05, 0.5, 0.9, 1.3] {
                let [_, d1, d2] = f.eval(x);
                let fd1 = (f.eval(x + h)[0] - f.eval(x - h)[0]) / (2.0 * h);
                let fd2 = (f.eval(x + h)[1] - f.eval(x - h)[1]) / (2.0 * h);
                assert!(
                    (d1 - fd1).abs() < 1e-7 * (1.0 + d1.abs()),
                    "{f:?} slope at {x}"
                );
                assert!(
                    (d2 - fd2).abs() < 1e-6 * (1.0 + d2.abs()),
                    "{f:?} curvature at {x}"
                );
            }
        }
    }

    #[test]
    fn mismatched_lengths_are_rejected() {
        let err = Function::simm_spline(vec![0.0, 1.0, 2.0], vec![0.0, 1.0]).unwrap_err();
        assert_eq!(
            err,
            FunctionError::MismatchedLengths {
                kind: "SimmSpline",
                nx: 3,
                ny: 2
            }
        );
    }
}
