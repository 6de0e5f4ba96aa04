//! The statistics a sweep reports: Wilson's interval for a pass rate, quantiles, and
//! Spearman's rank correlation.

/// The 97.5 % point of the standard normal: a two-sided 95 % interval.
const Z95: f64 = 1.959_963_984_540_054;

/// Wilson's score interval for `passed` successes in `n` trials, at 95 %: `[lo, hi]` as
/// fractions (`[0, 1]` for no trials). Unlike the normal approximation it stays within
/// `[0, 1]` and is not empty at 0 or n successes.
pub fn wilson(passed: u64, n: u64) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let (n, p) = (n as f64, passed as f64 / n as f64);
    let z2 = Z95 * Z95;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = Z95 * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / (1.0 + z2 / n);
    [(centre - half).max(0.0), (centre + half).min(1.0)]
}

/// The `q`-quantile of `sorted` (ascending, by `total_cmp`), interpolated linearly
/// between the order statistics (R's and NumPy's default, "type 7"); NaN when empty.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    match sorted.len() {
        0 => f64::NAN,
        1 => sorted[0],
        n => {
            let h = q * (n - 1) as f64;
            let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
            sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
        }
    }
}

/// The values sorted for [`quantile`].
pub fn sorted(values: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut v: Vec<f64> = values.collect();
    v.sort_by(f64::total_cmp);
    v
}

/// Each value's rank from 1, ties given the mean of the ranks they span (a NaN ranks
/// above every number).
fn ranks(values: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    let mut ranks = vec![0.0; values.len()];
    let mut i = 0;
    while i < order.len() {
        let mut j = i;
        while j + 1 < order.len() && values[order[j + 1]].total_cmp(&values[order[i]]).is_eq() {
            j += 1;
        }
        let mean = (i + j) as f64 / 2.0 + 1.0;
        for &k in &order[i..=j] {
            ranks[k] = mean;
        }
        i = j + 1;
    }
    ranks
}

/// Spearman's rank correlation of `a` and `b` (the Pearson correlation of their ranks),
/// or None when either does not vary.
pub fn spearman(a: &[f64], b: &[f64]) -> Option<f64> {
    let (ra, rb) = (ranks(a), ranks(b));
    let n = ra.len() as f64;
    let (ma, mb) = (ra.iter().sum::<f64>() / n, rb.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in ra.iter().zip(&rb) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    (saa > 0.0 && sbb > 0.0).then(|| sab / (saa * sbb).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_its_formula_at_known_points() {
        // 0 of 10: [0, 0.2775]; 5 of 10: [0.2366, 0.7634] (Wilson 1927, as tabulated by
        // Newcombe 1998, Table I).
        let [lo, hi] = wilson(0, 10);
        assert_eq!(lo, 0.0);
        assert!((hi - 0.2775).abs() < 1e-4, "{hi}");
        let [lo, hi] = wilson(5, 10);
        assert!((lo - 0.2366).abs() < 1e-4 && (hi - 0.7634).abs() < 1e-4, "{lo} {hi}");
        let [lo, hi] = wilson(10, 10);
        assert!((lo - 0.7225).abs() < 1e-4 && (hi - 1.0).abs() < 1e-15, "{lo} {hi}");
    }

    #[test]
    fn quantiles_interpolate_between_order_statistics() {
        let v = sorted([4.0, 1.0, 3.0, 2.0].into_iter());
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert_eq!(quantile(&v, 1.0), 4.0);
        assert_eq!(quantile(&v, 0.5), 2.5);
        assert!(quantile(&[], 0.5).is_nan());
    }

    #[test]
    fn spearman_sees_monotone_relations_and_averages_ties() {
        let a = [1.0, 2.0, 3.0, 4.0, 5.0];
        let cubes: Vec<f64> = a.iter().map(|x| x * x * x).collect();
        assert_eq!(spearman(&a, &cubes), Some(1.0));
        let falling: Vec<f64> = a.iter().map(|x| -x).collect();
        assert_eq!(spearman(&a, &falling), Some(-1.0));
        assert_eq!(spearman(&a, &[1.0; 5]), None);
        // Ties: ranks [1.5, 1.5, 3, 4, 5] against [1, 2, 3, 4, 5].
        let r = spearman(&[0.0, 0.0, 1.0, 2.0, 3.0], &a).unwrap();
        assert!((r - 0.974_679_434_480_896_4).abs() < 1e-12, "{r}");
    }
}
