//! Temporal smoothing of parameter curves with gaps.
//!
//! A curve is one value per frame, `None` where the frame has no measurement
//! (dropped, no face, rejected as an outlier). Every smoother returns a value
//! for every frame: gaps are bridged.
//!
//! # Noise
//! The measurement noise of a channel is estimated from the curve itself, robustly:
//! for white noise of variance σ² on a smooth curve the second difference
//! `Δ²x_t = x_{t+1} − 2x_t + x_{t−1}` has variance 6σ², so
//! `σ̂ = 1.4826 · MAD(Δ²x) / √6` over the runs of consecutive measured frames
//! (motion adds `ẍ·dt²`, small against the noise at video rates).
//!
//! # Kalman (the default)
//! Per channel a constant-velocity model, state `(x, ẋ)`, white acceleration
//! of spectral density `q`:
//!
//! ```text
//! F = [1 dt; 0 1],   Q = q [dt³/3 dt²/2; dt²/2 dt],   R = σ̂²,
//! q = σ̂² / (dt₀ · (S·τ)⁴)
//! ```
//!
//! (S the strength, τ = [`KALMAN_TAU`] seconds, dt₀ the median frame
//! interval): the smoother's time scale is ∝ S·τ whatever the noise level. A
//! forward filter, then the Rauch–Tung–Striebel backward pass (the smoothed
//! curve uses the frames after as well as before). Before the first and after
//! the last measurement the curve holds its end value.
//!
//! # One Euro (for comparison)
//! Casiez et al. 2012: a first-order low-pass whose cutoff rises with the
//! speed, `f_c = f_min + b·|ẋ̂|/σ̂` (the speed in noise units), with
//! `f_min = ONE_EURO_MIN_CUTOFF / S`. Causal; bridged frames hold the last value.

/// Which smoother: see the module docs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Smoother {
    /// Constant-velocity Kalman filter with the RTS backward pass (offline).
    #[default]
    Kalman,
    /// The One Euro filter (causal).
    OneEuro,
    /// No smoothing: the per-frame values; gaps interpolated linearly.
    Off,
}

impl std::str::FromStr for Smoother {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "kalman" => Ok(Self::Kalman),
            "one-euro" | "oneeuro" => Ok(Self::OneEuro),
            "off" | "none" => Ok(Self::Off),
            _ => Err(format!(
                "unknown smoother {s:?}: expected \"kalman\", \"one-euro\" or \"off\""
            )),
        }
    }
}

/// The Kalman smoother's time scale at strength 1, seconds.
pub const KALMAN_TAU: f64 = 0.18;
/// The One Euro filter's minimum cutoff at strength 1, Hz.
pub const ONE_EURO_MIN_CUTOFF: f64 = 1.5;
/// The One Euro filter's speed coefficient (per noise unit per second).
pub const ONE_EURO_BETA: f64 = 0.02;
/// The derivative cutoff of the One Euro filter, Hz.
const ONE_EURO_D_CUTOFF: f64 = 1.0;

/// The robust noise estimate σ̂ of a curve (see the module docs); 0 when
/// fewer than three consecutive measurements exist.
#[must_use]
pub fn noise_level(values: &[Option<f64>]) -> f64 {
    let mut d2: Vec<f64> = values
        .windows(3)
        .filter_map(|w| match (w[0], w[1], w[2]) {
            (Some(a), Some(b), Some(c)) => Some(a - 2.0 * b + c),
            _ => None,
        })
        .collect();
    if d2.is_empty() {
        return 0.0;
    }
    let med = median(&mut d2);
    let mut dev: Vec<f64> = d2.iter().map(|v| (v - med).abs()).collect();
    1.4826 * median(&mut dev) / 6f64.sqrt()
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return 0.0;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The median interval between consecutive times (1/30 s for fewer than two).
#[must_use]
pub fn median_interval(times: &[f64]) -> f64 {
    let mut d: Vec<f64> = times
        .windows(2)
        .map(|w| w[1] - w[0])
        .filter(|d| *d > 0.0)
        .collect();
    if d.is_empty() {
        1.0 / 30.0
    } else {
        median(&mut d)
    }
}

/// Smooths one channel (`times` increasing, one value or gap per time) with
/// strength `strength` (> 0; larger is smoother) and noise `sigma` (e.g.
/// [`noise_level`]; `sigma = 0` returns the values, gaps bridged).
#[must_use]
pub fn smooth(
    smoother: Smoother,
    times: &[f64],
    values: &[Option<f64>],
    sigma: f64,
    strength: f64,
) -> Vec<f64> {
    if !(sigma > 0.0 && strength > 0.0) {
        return hold(values);
    }
    match smoother {
        Smoother::Kalman => kalman(times, values, sigma, strength),
        Smoother::OneEuro => bridge(times, values, one_euro(times, values, sigma, strength)),
        Smoother::Off => bridge(times, values, hold(values)),
    }
}

/// Interior gaps linearly interpolated in time between the values at their
/// ends; leading and trailing gaps hold the nearest value.
fn bridge(times: &[f64], values: &[Option<f64>], mut out: Vec<f64>) -> Vec<f64> {
    let known: Vec<usize> = (0..values.len()).filter(|&k| values[k].is_some()).collect();
    for w in known.windows(2) {
        let (a, b) = (w[0], w[1]);
        for k in a + 1..b {
            let s = (times[k] - times[a]) / (times[b] - times[a]).max(1e-12);
            out[k] = out[a] + s * (out[b] - out[a]);
        }
    }
    if let (Some(&first), Some(&last)) = (known.first(), known.last()) {
        let (f, l) = (out[first], out[last]);
        out[..first].iter_mut().for_each(|v| *v = f);
        out[last + 1..].iter_mut().for_each(|v| *v = l);
    }
    out
}

/// Gaps filled with the last value (the first value before it).
fn hold(values: &[Option<f64>]) -> Vec<f64> {
    let first = values.iter().flatten().next().copied().unwrap_or(0.0);
    let mut last = first;
    values
        .iter()
        .map(|v| {
            if let Some(v) = v {
                last = *v;
            }
            last
        })
        .collect()
}

/// The forward (causal) half of the Kalman smoother of one channel (module
/// docs): a constant-velocity state `(x, ẋ)` with covariance `P`, advanced in
/// time by [`KalmanFilter::predict`] and corrected by
/// [`KalmanFilter::update`]. [`smooth`] runs it forwards and then the RTS
/// pass backwards; [`crate::Stream`] runs it alone, frame by frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KalmanFilter {
    /// State `[x, ẋ]`.
    x: [f64; 2],
    /// Covariance `[p00, p01, p11]`.
    p: [f64; 3],
    /// The time of the state, seconds.
    t: f64,
    /// Process noise density `q`.
    q: f64,
    /// Measurement variance `r = σ²`.
    r: f64,
}

impl KalmanFilter {
    /// A filter at time `t` on its first measurement `z`, for noise `sigma`,
    /// strength `strength` and median frame interval `dt0` (module docs); the
    /// velocity starts vague, so the first measurements settle it.
    #[must_use]
    pub fn new(t: f64, z: f64, sigma: f64, strength: f64, dt0: f64) -> Self {
        let r = sigma * sigma;
        Self {
            x: [z, 0.0],
            p: [r, 0.0, r / (dt0 * dt0)],
            t,
            q: r / (dt0 * (strength * KALMAN_TAU).powi(4)),
            r,
        }
    }

    /// Advances the state to time `t` (`F`, `Q` of the module docs); a time
    /// not after the state's advances by 1 ns.
    pub fn predict(&mut self, t: f64) {
        let (x, p, q) = (self.x, self.p, self.q);
        let dt = (t - self.t).max(1e-9);
        self.x = [x[0] + dt * x[1], x[1]];
        self.p = [
            p[0] + 2.0 * dt * p[1] + dt * dt * p[2] + q * dt.powi(3) / 3.0,
            p[1] + dt * p[2] + q * dt * dt / 2.0,
            p[2] + q * dt,
        ];
        self.t = t;
    }

    /// Corrects the state with measurement `z`.
    pub fn update(&mut self, z: f64) {
        let (x, p) = (self.x, self.p);
        let s = p[0] + self.r;
        let (k0, k1) = (p[0] / s, p[1] / s);
        let nu = z - x[0];
        self.x = [x[0] + k0 * nu, x[1] + k1 * nu];
        self.p = [p[0] * (1.0 - k0), p[1] * (1.0 - k0), p[2] - k1 * p[1]];
    }

    /// The filtered value `x`.
    #[must_use]
    pub fn value(&self) -> f64 {
        self.x[0]
    }

    /// A new noise level `sigma` (and strength, frame interval), the state kept.
    pub fn set_noise(&mut self, sigma: f64, strength: f64, dt0: f64) {
        self.r = sigma * sigma;
        self.q = self.r / (dt0 * (strength * KALMAN_TAU).powi(4));
    }
}

fn kalman(times: &[f64], values: &[Option<f64>], sigma: f64, strength: f64) -> Vec<f64> {
    let n = values.len();
    let (Some(first), Some(last)) = (
        values.iter().position(Option::is_some),
        values.iter().rposition(Option::is_some),
    ) else {
        return vec![0.0; n];
    };
    let dt0 = median_interval(times);
    // Filtered and predicted states and covariances, [x, v] and [p00, p01, p11].
    let mut xf = vec![[0.0; 2]; n];
    let mut pf = vec![[0.0; 3]; n];
    let mut xp = vec![[0.0; 2]; n];
    let mut pp = vec![[0.0; 3]; n];
    let mut filter = KalmanFilter::new(
        times[first],
        values[first].unwrap_or(0.0),
        sigma,
        strength,
        dt0,
    );
    for t in first..=last {
        if t > first {
            filter.predict(times[t]);
        }
        xp[t] = filter.x;
        pp[t] = filter.p;
        if let Some(z) = values[t] {
            filter.update(z);
        }
        xf[t] = filter.x;
        pf[t] = filter.p;
    }
    // RTS: x_s(t) = x_f(t) + C (x_s(t+1) − x_p(t+1)), C = P_f Fᵀ P_p(t+1)⁻¹.
    let mut out = vec![0.0; n];
    let mut xs = xf[last];
    out[last] = xs[0];
    for t in (first..last).rev() {
        let dt = (times[t + 1] - times[t]).max(1e-9);
        let pf_t = pf[t];
        // P_f Fᵀ = [[p00 + dt p01, p01], [p01 + dt p11, p11]].
        let a = [
            [pf_t[0] + dt * pf_t[1], pf_t[1]],
            [pf_t[1] + dt * pf_t[2], pf_t[2]],
        ];
        let pn = pp[t + 1];
        let det = pn[0] * pn[2] - pn[1] * pn[1];
        if !(det.abs() > 0.0) {
            xs = xf[t];
        } else {
            let inv = [pn[2] / det, -pn[1] / det, pn[0] / det];
            let c = [
                [
                    a[0][0] * inv[0] + a[0][1] * inv[1],
                    a[0][0] * inv[1] + a[0][1] * inv[2],
                ],
                [
                    a[1][0] * inv[0] + a[1][1] * inv[1],
                    a[1][0] * inv[1] + a[1][1] * inv[2],
                ],
            ];
            let d = [xs[0] - xp[t + 1][0], xs[1] - xp[t + 1][1]];
            xs = [
                xf[t][0] + c[0][0] * d[0] + c[0][1] * d[1],
                xf[t][1] + c[1][0] * d[0] + c[1][1] * d[1],
            ];
        }
        out[t] = xs[0];
    }
    for v in &mut out[..first] {
        *v = values[first].unwrap_or(0.0);
    }
    let end = out[last];
    for v in &mut out[last + 1..] {
        *v = end;
    }
    out
}

/// The One Euro filter of one channel (module docs), causal: one
/// [`OneEuroFilter::update`] per measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OneEuroFilter {
    /// `(x̂, ẋ̂, time)` after the first measurement.
    state: Option<(f64, f64, f64)>,
    min_cutoff: f64,
    sigma: f64,
}

impl OneEuroFilter {
    /// A filter for noise `sigma` (> 0) and strength `strength` (> 0).
    #[must_use]
    pub fn new(sigma: f64, strength: f64) -> Self {
        Self {
            state: None,
            min_cutoff: ONE_EURO_MIN_CUTOFF / strength,
            sigma,
        }
    }

    /// Filters measurement `z` at time `t`; returns the filtered value.
    pub fn update(&mut self, t: f64, z: f64) -> f64 {
        let alpha = |cutoff: f64, dt: f64| {
            let tau = 1.0 / (2.0 * std::f64::consts::PI * cutoff);
            1.0 / (1.0 + tau / dt)
        };
        let next = match self.state {
            None => (z, 0.0, t),
            Some((x, dx, t0)) => {
                let dt = (t - t0).max(1e-9);
                let d = (z - x) / dt;
                let dx = dx + alpha(ONE_EURO_D_CUTOFF, dt) * (d - dx);
                let cutoff = self.min_cutoff + ONE_EURO_BETA * dx.abs() / self.sigma;
                (x + alpha(cutoff, dt) * (z - x), dx, t)
            }
        };
        self.state = Some(next);
        next.0
    }

    /// A new noise level `sigma`, the state kept.
    pub fn set_noise(&mut self, sigma: f64) {
        self.sigma = sigma;
    }

    /// The last filtered value (`None` before the first measurement).
    #[must_use]
    pub fn value(&self) -> Option<f64> {
        self.state.map(|s| s.0)
    }
}

fn one_euro(times: &[f64], values: &[Option<f64>], sigma: f64, strength: f64) -> Vec<f64> {
    let mut filter = OneEuroFilter::new(sigma, strength);
    let mut out = Vec::with_capacity(values.len());
    for (t, v) in times.iter().zip(values) {
        if let Some(z) = *v {
            filter.update(*t, z);
        }
        out.push(filter.value().unwrap_or(f64::NAN));
    }
    let first = out.iter().copied().find(|v| v.is_finite()).unwrap_or(0.0);
    for v in &mut out {
        if !v.is_finite() {
            *v = first;
        } else {
            break;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use template::rng::SplitMix64;

    fn noisy_sine(n: usize, sigma: f64, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<Option<f64>>) {
        let mut rng = SplitMix64::new(seed);
        let times: Vec<f64> = (0..n).map(|k| k as f64 / 30.0).collect();
        let truth: Vec<f64> = times.iter().map(|t| (t * 1.5).sin()).collect();
        let meas = truth
            .iter()
            .map(|x| Some(x + sigma * rng.normal()))
            .collect();
        (times, truth, meas)
    }

    fn rms(a: &[f64], b: &[f64]) -> f64 {
        (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
    }

    #[test]
    fn the_noise_estimate_finds_the_noise() {
        let (_, _, meas) = noisy_sine(3000, 0.02, 3);
        let s = noise_level(&meas);
        assert!((s - 0.02).abs() < 0.002, "{s}");
    }

    #[test]
    fn both_smoothers_reduce_the_error_and_bridge_gaps() {
        let (times, truth, mut meas) = noisy_sine(300, 0.02, 5);
        for k in [50, 51, 52, 53, 150] {
            meas[k] = None;
        }
        let raw: Vec<f64> = meas.iter().map(|v| v.unwrap_or(f64::NAN)).collect();
        let kept: Vec<usize> = (0..300).filter(|k| meas[*k].is_some()).collect();
        let pick = |v: &[f64]| kept.iter().map(|&k| v[k]).collect::<Vec<_>>();
        let e_raw = rms(&pick(&raw), &pick(&truth));
        let sigma = noise_level(&meas);
        let jitter = |v: &[f64]| {
            let d: Vec<f64> = v
                .windows(3)
                .map(|w| w[0] - 2.0 * w[1] + w[2])
                .filter(|d| d.is_finite())
                .collect();
            (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt()
        };
        for s in [Smoother::Kalman, Smoother::OneEuro] {
            let out = smooth(s, &times, &meas, sigma, 1.0);
            assert_eq!(out.len(), 300);
            assert!(out.iter().all(|v| v.is_finite()));
            assert!(
                jitter(&out) < 0.5 * jitter(&raw),
                "{s:?}: {} vs {}",
                jitter(&out),
                jitter(&raw)
            );
            let e = rms(&out, &truth);
            // The causal One Euro filter lags a moving curve; the RTS smoother does not.
            let bound = if s == Smoother::Kalman { 0.7 } else { 3.0 };
            assert!(e < bound * e_raw, "{s:?}: {e} vs raw {e_raw}");
            // a bridged frame lands near the curve
            assert!((out[52] - truth[52]).abs() < 0.1, "{s:?} {}", out[52]);
        }
    }

    #[test]
    fn a_constant_stays_constant() {
        let times: Vec<f64> = (0..50).map(|k| k as f64 / 30.0).collect();
        let meas = vec![Some(0.7); 50];
        for s in [Smoother::Kalman, Smoother::OneEuro, Smoother::Off] {
            let out = smooth(s, &times, &meas, 0.01, 2.0);
            assert!(out.iter().all(|v| (v - 0.7).abs() < 1e-12), "{s:?}");
        }
    }
}
