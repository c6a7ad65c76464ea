//! Signal tools between the lab and the MKO: a zero-lag Butterworth low-pass,
//! smoothed derivatives, resampling of plate data to the marker rate, a guard
//! that keeps the centre of pressure defined, and marker gap handling.

use crate::{ForcePlate, MarkerData, SignalError, Vec3};

/// A second-order section, `a[0] == 1`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Biquad {
    /// Numerator coefficients b0, b1, b2.
    pub b: [f64; 3],
    /// Denominator coefficients a0 (= 1), a1, a2:
    /// `y[n] = b0 x[n] + b1 x[n-1] + b2 x[n-2] - a1 y[n-1] - a2 y[n-2]`.
    pub a: [f64; 3],
}

/// Second-order Butterworth low-pass by the bilinear transform with
/// pre-warping (the same coefficients as scipy's `butter(2, fc / (fs / 2))`).
pub fn butterworth2_lowpass(cutoff_hz: f64, rate_hz: f64) -> Result<Biquad, SignalError> {
    if !(rate_hz > 0.0 && rate_hz.is_finite()) {
        return Err(SignalError::Rate(rate_hz));
    }
    let nyq = rate_hz / 2.0;
    if !(cutoff_hz > 0.0 && cutoff_hz < nyq) {
        return Err(SignalError::CutOff {
            cutoff_hz,
            nyquist_hz: nyq,
        });
    }
    let k = (std::f64::consts::PI * cutoff_hz / rate_hz).tan();
    let s2 = std::f64::consts::SQRT_2;
    let norm = 1.0 / (1.0 + s2 * k + k * k);
    let b0 = k * k * norm;
    Ok(Biquad {
        b: [b0, 2.0 * b0, b0],
        a: [
            1.0,
            2.0 * (k * k - 1.0) * norm,
            (1.0 - s2 * k + k * k) * norm,
        ],
    })
}

impl Biquad {
    /// State (transposed direct form II) of a filter that has seen a constant 1
    /// forever: scaled by the first sample it starts the filter without a jump.
    pub fn steady_state(&self) -> [f64; 2] {
        let g = (self.b[0] + self.b[1] + self.b[2]) / (self.a[0] + self.a[1] + self.a[2]);
        let z2 = self.b[2] - self.a[2] * g;
        let z1 = self.b[1] - self.a[1] * g + z2;
        [z1, z2]
    }
    /// Filter forward from state `z`.
    pub fn run(&self, x: &[f64], mut z: [f64; 2]) -> Vec<f64> {
        let [b0, b1, b2] = self.b;
        let [_, a1, a2] = self.a;
        x.iter()
            .map(|&xi| {
                let y = b0 * xi + z[0];
                z[0] = b1 * xi - a1 * y + z[1];
                z[1] = b2 * xi - a2 * y;
                y
            })
            .collect()
    }
    /// Forward then backward (zero phase), after extending both ends by an odd
    /// reflection of `padlen` samples (clamped to `x.len() - 1`), each pass started
    /// from the steady state of its first sample: the scipy `filtfilt` scheme.
    pub fn filtfilt(&self, x: &[f64], padlen: usize) -> Result<Vec<f64>, SignalError> {
        if let Some((index, &value)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(SignalError::NotFinite { index, value });
        }
        let n = x.len();
        if n < 2 {
            return Ok(x.to_vec());
        }
        let p = padlen.min(n - 1);
        let mut ext = Vec::with_capacity(n + 2 * p);
        ext.extend((1..=p).rev().map(|i| 2.0 * x[0] - x[i]));
        ext.extend_from_slice(x);
        ext.extend((1..=p).map(|i| 2.0 * x[n - 1] - x[n - 1 - i]));
        let zi = self.steady_state();
        let fwd = self.run(&ext, [zi[0] * ext[0], zi[1] * ext[0]]);
        let rev: Vec<f64> = fwd.into_iter().rev().collect();
        let back = self.run(&rev, [zi[0] * rev[0], zi[1] * rev[0]]);
        Ok(back.into_iter().rev().skip(p).take(n).collect())
    }
}

/// Edge padding used by [`lowpass`]: three periods of the cut-off, long enough
/// for the start-up transient of the 2nd-order section to die out.
pub fn default_padlen(rate_hz: f64, cutoff_hz: f64) -> usize {
    (3.0 * rate_hz / cutoff_hz).round() as usize
}

/// Zero-lag 4th-order Butterworth low-pass: a 2nd-order section run forward
/// and backward. Its gain is the square of the 2nd-order gain, so exactly 1/2
/// at `cutoff_hz` (no cut-off correction, as in OpenSim, Vicon and scipy usage).
pub fn lowpass(x: &[f64], rate_hz: f64, cutoff_hz: f64) -> Result<Vec<f64>, SignalError> {
    butterworth2_lowpass(cutoff_hz, rate_hz)?.filtfilt(x, default_padlen(rate_hz, cutoff_hz))
}

/// Analytic gain of [`lowpass`] at `f_hz`: |H(e^{jw})|^2 of the bilinear
/// 2nd-order Butterworth, = 1 / (1 + (tan(pi f/fs) / tan(pi fc/fs))^4).
pub fn lowpass_gain(f_hz: f64, cutoff_hz: f64, rate_hz: f64) -> f64 {
    let r = (std::f64::consts::PI * f_hz / rate_hz).tan()
        / (std::f64::consts::PI * cutoff_hz / rate_hz).tan();
    1.0 / (1.0 + r.powi(4))
}

/// The kinds of signal a trial carries, each with its own cut-off.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SignalKind {
    /// Marker trajectories.
    Markers,
    /// Generalised coordinates.
    Coordinates,
    /// Forces and moments.
    Forces,
}

/// Low-pass cut-offs per signal kind (Hz). The defaults follow docs/method.md (about
/// 6 Hz for slow lunges) and use the same cut-off for forces as for kinematics,
/// so that inverse dynamics does not mix differently smoothed signals.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CutOffs {
    /// Cut-off for marker trajectories (Hz).
    pub markers_hz: f64,
    /// Cut-off for generalised coordinates (Hz).
    pub coordinates_hz: f64,
    /// Cut-off for forces and moments (Hz).
    pub forces_hz: f64,
}

impl Default for CutOffs {
    fn default() -> Self {
        CutOffs {
            markers_hz: 6.0,
            coordinates_hz: 6.0,
            forces_hz: 6.0,
        }
    }
}

impl CutOffs {
    /// The cut-off for a kind of signal (Hz).
    pub fn for_kind(&self, kind: SignalKind) -> f64 {
        match kind {
            SignalKind::Markers => self.markers_hz,
            SignalKind::Coordinates => self.coordinates_hz,
            SignalKind::Forces => self.forces_hz,
        }
    }
}

/// [`lowpass`] of each gap-free run on its own; missing samples stay missing.
pub fn lowpass_segments(
    x: &[Option<f64>],
    rate_hz: f64,
    cutoff_hz: f64,
) -> Result<Vec<Option<f64>>, SignalError> {
    let bq = butterworth2_lowpass(cutoff_hz, rate_hz)?;
    let pad = default_padlen(rate_hz, cutoff_hz);
    let mut out = x.to_vec();
    let mut i = 0;
    while i < x.len() {
        if x[i].is_none() {
            i += 1;
            continue;
        }
        let s = i;
        while i < x.len() && x[i].is_some() {
            i += 1;
        }
        let seg: Vec<f64> = x[s..i].iter().map(|v| v.unwrap_or(0.0)).collect();
        for (k, y) in bq.filtfilt(&seg, pad)?.into_iter().enumerate() {
            out[s + k] = Some(y);
        }
    }
    Ok(out)
}

/// Low-pass every marker coordinate, each gap-free run on its own.
pub fn lowpass_markers(markers: &MarkerData, cutoff_hz: f64) -> Result<MarkerData, SignalError> {
    let mut out = markers.clone();
    for m in 0..markers.n_markers() {
        let traj = markers.trajectory(m);
        let mut axes = Vec::with_capacity(3);
        for k in 0..3 {
            let x: Vec<Option<f64>> = traj.iter().map(|p| p.map(|p| p[k])).collect();
            axes.push(lowpass_segments(&x, markers.rate, cutoff_hz)?);
        }
        let t: Vec<Option<Vec3>> = (0..traj.len())
            .map(|f| Some(Vec3::new(axes[0][f]?, axes[1][f]?, axes[2][f]?)))
            .collect();
        out.set_trajectory(m, &t);
    }
    Ok(out)
}

/// First derivative by central differences (second-order one-sided at the ends).
pub fn derivative(x: &[f64], rate_hz: f64) -> Vec<f64> {
    let n = x.len();
    match n {
        0 => Vec::new(),
        1 => vec![0.0],
        2 => vec![(x[1] - x[0]) * rate_hz; 2],
        _ => (0..n)
            .map(|i| {
                if i == 0 {
                    (-3.0 * x[0] + 4.0 * x[1] - x[2]) * rate_hz / 2.0
                } else if i == n - 1 {
                    (3.0 * x[n - 1] - 4.0 * x[n - 2] + x[n - 3]) * rate_hz / 2.0
                } else {
                    (x[i + 1] - x[i - 1]) * rate_hz / 2.0
                }
            })
            .collect(),
    }
}

/// A signal with its first and second time derivatives.
#[derive(Clone, Debug, PartialEq)]
pub struct Derivatives {
    /// The filtered signal (its own unit).
    pub value: Vec<f64>,
    /// First time derivative (unit per s).
    pub velocity: Vec<f64>,
    /// Second time derivative (unit per s^2).
    pub acceleration: Vec<f64>,
}

/// Smoothed differentiation (MKO velocities and accelerations): [`lowpass`],
/// then central differences twice. The filter's -6 dB point at `cutoff_hz`
/// bounds the noise that differentiation amplifies by (2 pi f)^2.
pub fn smoothed_derivatives(
    x: &[f64],
    rate_hz: f64,
    cutoff_hz: f64,
) -> Result<Derivatives, SignalError> {
    let value = lowpass(x, rate_hz, cutoff_hz)?;
    let velocity = derivative(&value, rate_hz);
    let acceleration = derivative(&velocity, rate_hz);
    Ok(Derivatives {
        value,
        velocity,
        acceleration,
    })
}

/// Linear interpolation of `(t_in, x)` at `t_out` (held constant outside the record).
pub fn resample_linear(t_in: &[f64], x: &[f64], t_out: &[f64]) -> Vec<f64> {
    let n = t_in.len().min(x.len());
    if n == 0 {
        return vec![f64::NAN; t_out.len()];
    }
    let mut j = 0;
    t_out
        .iter()
        .map(|&t| {
            if t <= t_in[0] {
                return x[0];
            }
            if t >= t_in[n - 1] {
                return x[n - 1];
            }
            while j + 1 < n && t_in[j + 1] < t {
                j += 1;
            }
            while j > 0 && t_in[j] > t {
                j -= 1;
            }
            let dt = t_in[j + 1] - t_in[j];
            if dt <= 0.0 {
                // Repeated time stamps: take the later sample.
                return x[j + 1];
            }
            x[j] + (t - t_in[j]) / dt * (x[j + 1] - x[j])
        })
        .collect()
}

/// A usual vertical-force threshold (N) below which the centre of pressure is
/// not trusted: well above plate noise (a few N), well below body weight.
pub const DEFAULT_COP_THRESHOLD_N: f64 = 20.0;

/// What to do with a plate's samples whose vertical force is below the threshold.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CopPolicy {
    /// Keep force and free moment as measured; hold the last defined COP.
    Hold,
    /// Set force and free moment to zero (the plate is unloaded); hold the COP.
    ZeroForce,
}

/// Keep the centre of pressure defined where the vertical force is below
/// `threshold_n` (N): held at the last loaded sample's COP (the first loaded
/// one before any load, the plate centre on a plate never loaded). Returns the
/// number of samples below the threshold. Never produces NaN.
pub fn guard_cop(plate: &mut ForcePlate, threshold_n: f64, policy: CopPolicy) -> usize {
    let fz = plate.vertical_force();
    let loaded: Vec<bool> = fz
        .iter()
        .zip(&plate.cop)
        .map(|(f, c)| *f >= threshold_n && c.iter().all(|v| v.is_finite()))
        .collect();
    let first = loaded.iter().position(|&l| l).map(|i| plate.cop[i]);
    let mut hold = first.unwrap_or(plate.centre);
    let mut below = 0;
    for (i, &is_loaded) in loaded.iter().enumerate() {
        if is_loaded {
            hold = plate.cop[i];
        } else {
            below += 1;
            plate.cop[i] = hold;
            if policy == CopPolicy::ZeroForce {
                plate.force[i] = Vec3::zeros();
                plate.free_moment[i] = Vec3::zeros();
            }
        }
    }
    below
}

/// Replace NaN COP as in [`guard_cop`] (forces and moments are finite: the
/// readers refuse anything else).
pub(crate) fn hold_nan_cop(plate: &mut ForcePlate) {
    guard_cop(plate, f64::MIN_POSITIVE, CopPolicy::Hold);
}

/// Plate data at other times (usually the marker frames), anti-aliased: the
/// force and the moment about the plate centre are low-passed at
/// `min(cutoff_hz, 0.4 x the new rate)` with [`lowpass`], interpolated
/// linearly, and the COP and free moment are recomputed from them, so the
/// wrench stays consistent. Below `cop_threshold_n` the COP is held ([`guard_cop`]).
#[allow(clippy::needless_range_loop)]
pub fn resample_plate(
    plate: &ForcePlate,
    t_out: &[f64],
    cutoff_hz: f64,
    cop_threshold_n: f64,
) -> Result<ForcePlate, SignalError> {
    if t_out.len() < 2 {
        return Err(SignalError::TooShort {
            what: "resample_plate target times",
            n: t_out.len(),
            min: 2,
        });
    }
    let out_rate = (t_out.len() - 1) as f64 / (t_out[t_out.len() - 1] - t_out[0]);
    let fc = cutoff_hz.min(0.4 * out_rate);
    let c = plate.centre;
    let moments = plate.moment_about(&c);
    let mut comps: Vec<Vec<f64>> = Vec::with_capacity(6);
    for k in 0..3 {
        comps.push(plate.force.iter().map(|f| f[k]).collect());
    }
    for k in 0..3 {
        comps.push(moments.iter().map(|m| m[k]).collect());
    }
    let mut res = Vec::with_capacity(6);
    for x in &comps {
        let y = lowpass(x, plate.rate, fc)?;
        res.push(resample_linear(&plate.times, &y, t_out));
    }
    let n = plate.up;
    let mut out = ForcePlate {
        rate: out_rate,
        times: t_out.to_vec(),
        force: Vec::new(),
        cop: Vec::new(),
        free_moment: Vec::new(),
        ..plate.clone()
    };
    for i in 0..t_out.len() {
        let f = Vec3::new(res[0][i], res[1][i], res[2][i]);
        let m = Vec3::new(res[3][i], res[4][i], res[5][i]);
        let fn_ = f.dot(&n);
        // M = r x F + T n with r in the surface plane: n x M = r (n.F).
        let (r, ok) = if fn_.abs() > 1e-9 {
            (n.cross(&m) / fn_, true)
        } else {
            (Vec3::zeros(), false)
        };
        out.force.push(f);
        out.cop.push(if ok {
            c + r
        } else {
            Vec3::new(f64::NAN, f64::NAN, f64::NAN)
        });
        out.free_moment.push(m - r.cross(&f));
    }
    guard_cop(
        &mut out,
        cop_threshold_n.max(f64::MIN_POSITIVE),
        CopPolicy::Hold,
    );
    Ok(out)
}

/// A run of frames where a marker is missing.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Gap {
    /// First missing frame.
    pub start: usize,
    /// Number of missing frames.
    pub len: usize,
    /// The gap touches the first or last frame (no data on one side: not fillable).
    pub at_edge: bool,
}

/// Gaps of one trajectory.
pub fn find_gaps<T>(traj: &[Option<T>]) -> Vec<Gap> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < traj.len() {
        if traj[i].is_some() {
            i += 1;
            continue;
        }
        let s = i;
        while i < traj.len() && traj[i].is_none() {
            i += 1;
        }
        out.push(Gap {
            start: s,
            len: i - s,
            at_edge: s == 0 || i == traj.len(),
        });
    }
    out
}

/// Gaps of every marker: `(marker index, gap)`.
pub fn marker_gaps(markers: &MarkerData) -> Vec<(usize, Gap)> {
    (0..markers.n_markers())
        .flat_map(|m| {
            find_gaps(&markers.trajectory(m))
                .into_iter()
                .map(move |g| (m, g))
        })
        .collect()
}

/// Natural cubic spline through `(t, y)` (t increasing), evaluated at `at`.
fn natural_spline(t: &[f64], y: &[f64], at: &[f64]) -> Vec<f64> {
    let n = t.len();
    if n == 2 {
        return at
            .iter()
            .map(|&u| y[0] + (y[1] - y[0]) * (u - t[0]) / (t[1] - t[0]))
            .collect();
    }
    let h: Vec<f64> = (0..n - 1).map(|i| t[i + 1] - t[i]).collect();
    // Second derivatives m[0] = m[n-1] = 0; Thomas algorithm for the interior.
    let mut m = vec![0.0; n];
    let k = n - 2;
    let mut diag = vec![0.0; k];
    let mut rhs = vec![0.0; k];
    for i in 0..k {
        diag[i] = 2.0 * (h[i] + h[i + 1]);
        rhs[i] = 6.0 * ((y[i + 2] - y[i + 1]) / h[i + 1] - (y[i + 1] - y[i]) / h[i]);
    }
    for i in 1..k {
        let w = h[i] / diag[i - 1];
        diag[i] -= w * h[i];
        rhs[i] -= w * rhs[i - 1];
    }
    for i in (0..k).rev() {
        let upper = if i + 1 < k { h[i + 1] * m[i + 2] } else { 0.0 };
        m[i + 1] = (rhs[i] - upper) / diag[i];
    }
    at.iter()
        .map(|&u| {
            let j = (0..n - 1).find(|&j| u <= t[j + 1]).unwrap_or(n - 2);
            let (a, b) = (t[j + 1] - u, u - t[j]);
            let hj = h[j];
            m[j] * a.powi(3) / (6.0 * hj)
                + m[j + 1] * b.powi(3) / (6.0 * hj)
                + (y[j] / hj - m[j] * hj / 6.0) * a
                + (y[j + 1] / hj - m[j + 1] * hj / 6.0) * b
        })
        .collect()
}

/// Samples on each side of a gap that the filling spline passes through.
pub const SPLINE_SUPPORT: usize = 5;

/// Fill interior gaps of at most `max_len` frames with a natural cubic spline
/// through up to [`SPLINE_SUPPORT`] seen frames on each side. Longer gaps and
/// gaps at the start or end stay missing (the MKO gives them weight 0).
/// Returns the gaps filled.
pub fn fill_gaps(traj: &mut [Option<Vec3>], max_len: usize) -> Vec<Gap> {
    let gaps = find_gaps(traj);
    let mut filled = Vec::new();
    for g in gaps {
        if g.at_edge || g.len > max_len {
            continue;
        }
        let before: Vec<usize> = (0..g.start)
            .rev()
            .filter(|&i| traj[i].is_some())
            .take(SPLINE_SUPPORT)
            .collect();
        let after: Vec<usize> = (g.start + g.len..traj.len())
            .filter(|&i| traj[i].is_some())
            .take(SPLINE_SUPPORT)
            .collect();
        let idx: Vec<usize> = before.into_iter().rev().chain(after).collect();
        let t: Vec<f64> = idx.iter().map(|&i| i as f64).collect();
        let at: Vec<f64> = (g.start..g.start + g.len).map(|i| i as f64).collect();
        let mut axes = Vec::with_capacity(3);
        for k in 0..3 {
            let y: Vec<f64> = idx.iter().map(|&i| traj[i].map_or(0.0, |p| p[k])).collect();
            axes.push(natural_spline(&t, &y, &at));
        }
        for (j, i) in (g.start..g.start + g.len).enumerate() {
            traj[i] = Some(Vec3::new(axes[0][j], axes[1][j], axes[2][j]));
        }
        filled.push(g);
    }
    filled
}

/// [`fill_gaps`] on every marker; returns `(marker index, gap)` of the gaps filled.
pub fn fill_marker_gaps(markers: &mut MarkerData, max_len: usize) -> Vec<(usize, Gap)> {
    let mut out = Vec::new();
    for m in 0..markers.n_markers() {
        let mut t = markers.trajectory(m);
        let filled = fill_gaps(&mut t, max_len);
        if !filled.is_empty() {
            markers.set_trajectory(m, &t);
            out.extend(filled.into_iter().map(|g| (m, g)));
        }
    }
    out
}
