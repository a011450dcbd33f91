//! Tail probabilities the run-selection test needs: the Student-t two-sided tail and the
//! binomial upper tail.

use fastslow_blr::ln_gamma;

/// Regularised incomplete beta function $I_x(a, b)$ for $a, b > 0$, $x \in [0, 1]$, by the
/// continued fraction of Numerical Recipes (modified Lentz), using the symmetry
/// $I_x(a,b) = 1 - I_{1-x}(b,a)$ where it converges faster. About 1e-14 accurate.
pub fn reg_inc_beta(x: f64, a: f64, b: f64) -> f64 {
    if x.is_nan() || x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    if x < (a + 1.0) / (a + b + 2.0) {
        ln_front.exp() * beta_cf(x, a, b) / a
    } else {
        1.0 - ln_front.exp() * beta_cf(1.0 - x, b, a) / b
    }
}

fn beta_cf(x: f64, a: f64, b: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < TINY {
        d = TINY;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..300 {
        let m = m as f64;
        let m2 = 2.0 * m;
        let aa = m * (b - m) * x / ((qam + m2) * (a + m2));
        d = 1.0 + aa * d;
        if d.abs() < TINY {
            d = TINY;
        }
        c = 1.0 + aa / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        h *= d * c;
        let aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));
        d = 1.0 + aa * d;
        if d.abs() < TINY {
            d = TINY;
        }
        c = 1.0 + aa / c;
        if c.abs() < TINY {
            c = TINY;
        }
        d = 1.0 / d;
        let del = d * c;
        h *= del;
        if (del - 1.0).abs() < 1e-15 {
            break;
        }
    }
    h
}

/// $P(|T_\nu| > t)$ for a standard Student-t with $\nu > 0$ degrees of freedom and $t \ge 0$:
/// $I_{\nu/(\nu + t^2)}(\nu/2, 1/2)$.
pub fn student_t_two_sided_tail(t: f64, dof: f64) -> f64 {
    reg_inc_beta(dof / (dof + t * t), 0.5 * dof, 0.5)
}

/// The probability that a predictive Student-t with $\nu$ degrees of freedom puts beyond
/// $\pm k$ of its own standard deviations: $P(|T_\nu| > k\sqrt{\nu/(\nu-2)})$; zero for
/// $\nu \le 2$ (infinite variance, no point is ever beyond the band).
pub fn tail_beyond_k_sigma(k: f64, dof: f64) -> f64 {
    if dof <= 2.0 {
        return 0.0;
    }
    student_t_two_sided_tail(k * (dof / (dof - 2.0)).sqrt(), dof)
}

/// Upper tail $P(K \ge k)$ of $K \sim \mathrm{Binomial}(n, p)$.
pub fn binomial_upper_tail(k: usize, n: usize, p: f64) -> f64 {
    if k == 0 {
        return 1.0;
    }
    if k > n {
        return 0.0;
    }
    if p <= 0.0 {
        return 0.0;
    }
    if p >= 1.0 {
        return 1.0;
    }
    let (nf, kf) = (n as f64, k as f64);
    let ln_pmf_k = ln_gamma(nf + 1.0) - ln_gamma(kf + 1.0) - ln_gamma(nf - kf + 1.0)
        + kf * p.ln()
        + (nf - kf) * (1.0 - p).ln();
    // Σ_{i ≥ k} pmf(i) = pmf(k)·Σ_i r_i with the ratio pmf(i+1)/pmf(i) = (n−i)/(i+1)·p/(1−p).
    let odds = p / (1.0 - p);
    let mut term = 1.0;
    let mut sum = 1.0;
    for i in k..n {
        term *= (n - i) as f64 / (i + 1) as f64 * odds;
        sum += term;
        // Past the mode the terms fall geometrically: stop once they no longer change the sum.
        if term < 1e-17 * sum && (i as f64) > nf * p {
            break;
        }
    }
    (ln_pmf_k.exp() * sum).min(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn student_tails_match_closed_forms() {
        for t in [0.0, 0.3, 1.0, 2.5, 10.0] {
            // ν = 1 (Cauchy): P(|T| > t) = 1 − (2/π) atan t.
            let cauchy = 1.0 - 2.0 / std::f64::consts::PI * f64::atan(t);
            assert!(
                (student_t_two_sided_tail(t, 1.0) - cauchy).abs() < 1e-13,
                "t={t}"
            );
            // ν = 2: P(|T| > t) = 1 − t/√(2 + t²).
            let two = 1.0 - t / (2.0 + t * t).sqrt();
            assert!(
                (student_t_two_sided_tail(t, 2.0) - two).abs() < 1e-13,
                "t={t}"
            );
        }
        // Large ν: the Gaussian 2σ tail, 2(1 − Φ(2)) = 0.045500263896358.
        assert!((tail_beyond_k_sigma(2.0, 1e8) - 0.045_500_263_896_358).abs() < 1e-7);
        // Tabled quantile: t_{0.975, 5} = 2.570582, so P(|T_5| > 2.570582) = 0.05.
        assert!((student_t_two_sided_tail(2.570_582, 5.0) - 0.05).abs() < 1e-6);
        // Beyond 2 standard deviations (t = 2√(5/3) = 2.582) slightly less than 5 %, yet more
        // than the Gaussian's 4.55 %.
        let p5 = tail_beyond_k_sigma(2.0, 5.0);
        assert!(p5 > 0.0455 && p5 < 0.05, "{p5}");
        assert_eq!(tail_beyond_k_sigma(2.0, 2.0), 0.0);
    }

    #[test]
    fn binomial_tail_matches_direct_sum() {
        let (n, p) = (30usize, 0.0455f64);
        let choose = |n: usize, k: usize| -> f64 {
            (0..k).map(|i| (n - i) as f64 / (i + 1) as f64).product()
        };
        for k in 0..=n {
            let direct: f64 = (k..=n)
                .map(|i| choose(n, i) * p.powi(i as i32) * (1.0 - p).powi((n - i) as i32))
                .sum();
            let got = binomial_upper_tail(k, n, p);
            assert!(
                (got - direct).abs() < 1e-13 * (1.0 + direct),
                "k={k}: {got} vs {direct}"
            );
        }
        // With 30 points and p = 4.55 %, 4 excursions are already significant at 5 %, 3 are not.
        assert!(binomial_upper_tail(3, n, p) > 0.05);
        assert!(binomial_upper_tail(4, n, p) < 0.05);
        assert_eq!(binomial_upper_tail(31, n, p), 0.0);
    }
}
