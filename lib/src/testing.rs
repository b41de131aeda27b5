//! Helpers the library's unit tests share: the one finite-difference checker (central
//! differences and the relative error the gradient tests compare with), and the check that
//! an option is refused as a usage error naming its flag.

/// The central difference `(f(x + h·eᵢ) − f(x − h·eᵢ)) / 2h` of `f` at `x` along
/// coordinate `i`.
pub fn central_difference(f: &dyn Fn(&[f64]) -> f64, x: &[f64], i: usize, h: f64) -> f64 {
    let mut y = x.to_vec();
    y[i] = x[i] + h;
    let plus = f(&y);
    y[i] = x[i] - h;
    let minus = f(&y);
    (plus - minus) / (2.0 * h)
}

/// [`central_difference`] along every coordinate of `x`.
pub fn central_differences(f: &dyn Fn(&[f64]) -> f64, x: &[f64], h: f64) -> Vec<f64> {
    (0..x.len()).map(|i| central_difference(f, x, i, h)).collect()
}

/// `|a − n| / max(|a|, |n|, floor)`: an analytic derivative `a` against a numeric `n`,
/// relative to the larger, with `floor` keeping two vanishing ones from dividing by zero.
pub fn relative_error(a: f64, n: f64, floor: f64) -> f64 {
    (a - n).abs() / a.abs().max(n.abs()).max(floor)
}

/// Asserts that `checked` (an options check) failed with a usage error naming `flag`.
#[track_caller]
pub fn assert_usage_naming(checked: crate::Result<()>, flag: &str) {
    let e = checked.expect_err(flag);
    assert_eq!(e.kind(), crate::ErrorKind::Usage, "{flag}: {e}");
    assert!(e.to_string().contains(flag), "{flag}: {e}");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn central_differences_of_a_cubic_are_exact_to_h_squared() {
        // f = x³ + 2xy: ∂x = 3x² + 2y, ∂y = 2x.
        let f = |v: &[f64]| v[0].powi(3) + 2.0 * v[0] * v[1];
        let d = central_differences(&f, &[1.5, -0.5], 1e-4);
        assert!((d[0] - (3.0 * 2.25 - 1.0)).abs() < 1e-7 && (d[1] - 3.0).abs() < 1e-9, "{d:?}");
        assert_eq!(relative_error(2.0, 1.0, 1e-6), 0.5);
        assert_eq!(relative_error(0.0, 0.0, 1e-6), 0.0);
    }
}
