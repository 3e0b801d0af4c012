//! Means and 95 % confidence intervals (Student's t), for the experiment summaries.

/// Two-sided 95 % critical values of Student's t for 1..=30 degrees of freedom.
const T95: [f64; 30] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131, 2.120,
    2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
];

pub fn t95(df: usize) -> f64 {
    match df {
        0 => f64::NAN,
        1..=30 => T95[df - 1],
        31..=60 => 2.000,
        61..=120 => 1.980,
        _ => 1.960,
    }
}

/// Mean, 95 % half-width and sample size of some numbers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub n: usize,
    pub mean: f64,
    /// Half-width of the 95 % confidence interval of the mean (NaN for n < 2).
    pub ci95: f64,
    pub min: f64,
    pub max: f64,
}

impl Estimate {
    pub fn of(values: &[f64]) -> Self {
        let n = values.len();
        if n == 0 {
            return Estimate { n, mean: f64::NAN, ci95: f64::NAN, min: f64::NAN, max: f64::NAN };
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let ci95 = if n < 2 {
            f64::NAN
        } else {
            let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
            t95(n - 1) * (var / n as f64).sqrt()
        };
        let min = values.iter().copied().fold(f64::INFINITY, f64::min);
        let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        Estimate { n, mean, ci95, min, max }
    }

    pub fn lo(&self) -> f64 {
        self.mean - self.ci95.max(0.0)
    }

    pub fn hi(&self) -> f64 {
        self.mean + self.ci95.max(0.0)
    }

    /// "4.20 ± 0.53" (or "4.20" when there is no interval).
    pub fn show(&self) -> String {
        if self.n == 0 {
            "–".into()
        } else if self.ci95.is_finite() {
            format!("{:.2} ± {:.2}", self.mean, self.ci95)
        } else {
            format!("{:.2}", self.mean)
        }
    }
}

/// One value per run (the run's index in its configuration; run k has seed + k), so that two
/// configurations run on the same seeds can be compared run by run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PerRun(pub std::collections::BTreeMap<u64, f64>);

impl PerRun {
    #[cfg(test)]
    pub fn from_pairs(pairs: &[(u64, f64)]) -> Self {
        PerRun(pairs.iter().copied().collect())
    }
    pub fn insert(&mut self, run: u64, value: f64) {
        self.0.insert(run, value);
    }
    /// The values in run order.
    pub fn values(&self) -> Vec<f64> {
        self.0.values().copied().collect()
    }
    pub fn len(&self) -> usize {
        self.0.len()
    }
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
    pub fn est(&self) -> Estimate {
        Estimate::of(&self.values())
    }
    pub fn get(&self, run: u64) -> Option<f64> {
        self.0.get(&run).copied()
    }
}

/// Least-squares slope and R^2 of y on x.
pub fn linear_fit(x: &[f64], y: &[f64]) -> (f64, f64) {
    let n = x.len().min(y.len()) as f64;
    if n < 2.0 {
        return (f64::NAN, f64::NAN);
    }
    let mx = x.iter().sum::<f64>() / n;
    let my = y.iter().sum::<f64>() / n;
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
    let syy: f64 = y.iter().map(|b| (b - my).powi(2)).sum();
    let slope = sxy / sxx;
    let r2 = if syy == 0.0 { 1.0 } else { sxy * sxy / (sxx * syy) };
    (slope, r2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_interval() {
        let e = Estimate::of(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(e.mean, 2.5);
        // s = 1.291, se = 0.6455, t(3) = 3.182
        assert!((e.ci95 - 3.182 * (1.666_666_7f64 / 4.0).sqrt()).abs() < 1e-6);
        assert!(Estimate::of(&[5.0]).ci95.is_nan());
        assert_eq!(Estimate::of(&[]).n, 0);
    }

    #[test]
    fn fit() {
        let (s, r2) = linear_fit(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0]);
        assert!((s - 2.0).abs() < 1e-12 && (r2 - 1.0).abs() < 1e-12);
        // Not a line: y = 0, 2, 1 on x = 0, 1, 2: sxy = 1, sxx = 2, syy = 2.
        let (s, r2) = linear_fit(&[0.0, 1.0, 2.0], &[0.0, 2.0, 1.0]);
        assert!((s - 0.5).abs() < 1e-12 && (r2 - 0.25).abs() < 1e-12, "{s} {r2}");
        let (s, r2) = linear_fit(&[1.0], &[1.0]);
        assert!(s.is_nan() && r2.is_nan(), "one point fits no line");
        assert_eq!(linear_fit(&[1.0, 3.0], &[1.0, 2.0]), (0.5, 1.0), "two points fit one");
    }

    #[test]
    fn t_has_its_table_then_its_large_sample_values() {
        assert!(t95(0).is_nan());
        assert_eq!((t95(1), t95(9), t95(30)), (12.706, 2.262, 2.042));
        assert_eq!((t95(31), t95(60), t95(61), t95(120), t95(121)), (2.000, 2.000, 1.980, 1.980, 1.960));
    }

    #[test]
    fn the_interval_of_two_values_and_its_ends() {
        // 1 and 3: mean 2, s^2 = 2, se = 1, t(1) = 12.706.
        let e = Estimate::of(&[1.0, 3.0]);
        assert_eq!((e.n, e.mean, e.ci95, e.min, e.max), (2, 2.0, 12.706, 1.0, 3.0));
        assert_eq!((e.lo(), e.hi()), (2.0 - 12.706, 2.0 + 12.706));
        assert_eq!(e.show(), "2.00 ± 12.71");
        // One value: no interval, both ends at the mean.
        let one = Estimate::of(&[4.0]);
        assert_eq!((one.lo(), one.hi(), one.show()), (4.0, 4.0, "4.00".to_string()));
        assert_eq!(Estimate::of(&[]).show(), "–");
    }

    #[test]
    fn runs_are_kept_by_their_index() {
        let mut r = PerRun::default();
        assert!(r.is_empty());
        assert_eq!(r.len(), 0);
        r.insert(3, 1.5);
        r.insert(1, 0.5);
        assert!(!r.is_empty());
        assert_eq!((r.len(), r.values(), r.get(3), r.get(2)), (2, vec![0.5, 1.5], Some(1.5), None));
    }
}
