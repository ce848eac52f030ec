//! Observed order of convergence: least squares of `log e = log C + p log dx`.

use serde::Serialize;

/// A fitted power law `e ≈ C dx^p`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct OrderFit {
    /// The observed order `p`.
    pub order: f64,
    /// The constant `C`.
    pub constant: f64,
    /// Coefficient of determination of the log–log fit.
    pub r_squared: f64,
}

/// Fits `e ≈ C dx^p` to pairs `(dx, e)` by least squares in log–log space.
/// Returns `None` with fewer than two usable (positive, finite) pairs or when all
/// `dx` are equal.
pub fn fit_order(points: &[(f64, f64)]) -> Option<OrderFit> {
    let logs: Vec<(f64, f64)> = points
        .iter()
        .filter(|(dx, e)| *dx > 0.0 && *e > 0.0 && dx.is_finite() && e.is_finite())
        .map(|(dx, e)| (dx.ln(), e.ln()))
        .collect();
    if logs.len() < 2 {
        return None;
    }
    let n = logs.len() as f64;
    let mx = logs.iter().map(|p| p.0).sum::<f64>() / n;
    let my = logs.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = logs.iter().map(|p| (p.0 - mx).powi(2)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let sxy: f64 = logs.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let syy: f64 = logs.iter().map(|p| (p.1 - my).powi(2)).sum();
    let order = sxy / sxx;
    let intercept = my - order * mx;
    let r_squared = if syy > 0.0 {
        sxy * sxy / (sxx * syy)
    } else {
        1.0
    };
    Some(OrderFit {
        order,
        constant: intercept.exp(),
        r_squared,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_an_exact_power_law() {
        let pts: Vec<_> = [0.1, 0.05, 0.025, 0.0125]
            .iter()
            .map(|&dx: &f64| (dx, 3.0 * dx.powf(1.7)))
            .collect();
        let fit = fit_order(&pts).expect("four points fit");
        assert!((fit.order - 1.7).abs() < 1e-12);
        assert!((fit.constant - 3.0).abs() < 1e-10);
        assert!((fit.r_squared - 1.0).abs() < 1e-12);
    }

    #[test]
    fn refuses_degenerate_input() {
        assert!(fit_order(&[(0.1, 1.0)]).is_none());
        assert!(fit_order(&[(0.1, 1.0), (0.1, 2.0)]).is_none());
        assert!(fit_order(&[(0.1, 0.0), (0.2, -1.0)]).is_none());
    }
}
