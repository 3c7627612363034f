//! Time-series tools and fits against synthetic data with known answers (fixed seeds).

use approx::assert_relative_eq;
use dem_analysis::{
    AnalysisError, ErrorScaling, RelaxationModel, RelaxationSettings, bagnold_fit, block_average,
    collision_time, mser_onset, power_law_fit, power_law_prefactor_fit, relaxation_fit,
    steady_state_average,
};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

/// A standard normal deviate (Box–Muller).
fn gauss(rng: &mut Pcg64) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// AR(1) series `x_t = φ x_{t−1} + ε_t`, unit innovations, started stationary.
fn ar1(phi: f64, n: usize, seed: u64) -> Vec<f64> {
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut x = gauss(&mut rng) / (1.0 - phi * phi).sqrt();
    (0..n)
        .map(|_| {
            x = phi * x + gauss(&mut rng);
            x
        })
        .collect()
}

/// Exact standard error of the mean of `n` samples of a stationary AR(1) series:
/// `Var(x̄) = σ²/n [1 + 2 Σ_{k=1}^{n−1} (1 − k/n) φ^k]`, `σ² = 1/(1 − φ²)`.
fn ar1_error(phi: f64, n: usize) -> f64 {
    let var = 1.0 / (1.0 - phi * phi);
    let mut s = 1.0;
    let mut pk = 1.0;
    for k in 1..n {
        pk *= phi;
        if pk < 1e-300 {
            break;
        }
        s += 2.0 * (1.0 - k as f64 / n as f64) * pk;
    }
    (var / n as f64 * s).sqrt()
}

#[test]
fn block_error_matches_ar1_analytic_error() {
    let n = 1 << 17;
    for (phi, seed) in [(0.9, 1), (0.9, 2), (0.5, 3), (0.97, 4)] {
        let x = ar1(phi, n, seed);
        let b = block_average(&x).unwrap();
        let exact = ar1_error(phi, n);
        assert!(b.converged, "φ = {phi}: no plateau");
        // the brief's tolerance: 20% of the analytic error
        assert!(
            (b.error / exact - 1.0).abs() < 0.2,
            "φ = {phi}, seed {seed}: blocking {} vs exact {exact}",
            b.error
        );
        // and the naive error (block size 1) is far too small for correlated data
        if phi >= 0.9 {
            assert!(b.levels[0].error < 0.5 * exact);
        }
    }
}

#[test]
fn block_error_of_white_noise_is_sigma_over_sqrt_n() {
    let n = 1 << 14;
    let x = ar1(0.0, n, 9);
    let b = block_average(&x).unwrap();
    // white noise: σ/√n; the estimate's own scatter is ≈ 1/√(2·n/2) ≈ 1%, allow 10%
    assert_relative_eq!(b.error, 1.0 / (n as f64).sqrt(), max_relative = 0.1);
    assert!(b.block_size <= 4);
    assert!(matches!(
        block_average(&[1.0]),
        Err(AnalysisError::TooFewPoints { .. })
    ));
    assert!(matches!(
        block_average(&[1.0, f64::NAN, 2.0]),
        Err(AnalysisError::InvalidValue { index: 1, .. })
    ));
    let constant = block_average(&[2.0; 64]).unwrap();
    assert_eq!((constant.mean, constant.error), (2.0, 0.0));
}

#[test]
fn steady_state_average_over_the_final_window() {
    // strain 0..1000 in steps of 0.25; P relaxes from 5 to 1 (τ = 50 strain units) plus
    // AR(1) noise of standard deviation 0.1.
    let n = 4001;
    let strain: Vec<f64> = (0..n).map(|k| 0.25 * k as f64).collect();
    let noise = ar1(0.8, n, 21);
    let values: Vec<f64> = strain
        .iter()
        .zip(&noise)
        .map(|(g, e)| 1.0 + 4.0 * (-g / 50.0).exp() + 0.06 * e)
        .collect();
    let s = steady_state_average(&strain, &values, 300.0).unwrap();
    assert_eq!(s.samples, 1201);
    assert_eq!((s.strain_start, s.strain_end), (700.0, 1000.0));
    assert!(
        (s.mean - 1.0).abs() < 3.0 * s.error,
        "{} ± {}",
        s.mean,
        s.error
    );
    // exact error of the window mean (AR(1) of std 0.06·σ_x): within 30% for this short window
    let exact = 0.06 * ar1_error(0.8, 1201);
    assert!(
        (s.error / exact - 1.0).abs() < 0.3,
        "{} vs {exact}",
        s.error
    );

    // MSER-5 puts the onset where the transient has died down into the noise
    let onset = mser_onset(&values, 5).unwrap();
    let onset_strain = strain[onset.index];
    assert!(
        (100.0..=600.0).contains(&onset_strain),
        "onset at strain {onset_strain}"
    );
    assert_eq!(onset.index % 5, 0);

    assert!(matches!(
        steady_state_average(&strain, &values[1..], 300.0),
        Err(AnalysisError::LengthMismatch { .. })
    ));
    assert!(matches!(
        steady_state_average(&strain, &values, -1.0),
        Err(AnalysisError::InvalidParameter { .. })
    ));
    assert!(matches!(
        steady_state_average(&strain, &values, 1e-9),
        Err(AnalysisError::TooFewPoints { found: 1, .. })
    ));
    assert!(mser_onset(&values[..10], 5).is_err());
    assert!(mser_onset(&values, 0).is_err());
}

#[test]
fn mser_on_a_step_finds_the_step() {
    // 200 samples at 10, then 800 at 0, small noise: onset right after the step.
    let mut rng = Pcg64::seed_from_u64(5);
    let x: Vec<f64> = (0..1000)
        .map(|k| if k < 200 { 10.0 } else { 0.0 } + 0.01 * gauss(&mut rng))
        .collect();
    let onset = mser_onset(&x, 1).unwrap();
    assert!((200..=205).contains(&onset.index), "{}", onset.index);
}

#[test]
fn power_law_recovers_bagnold_parameters_within_errors() {
    // P/k_n = 180 (γ̇ t_col)^2 with 5% log-normal scatter, nine rates over three decades.
    let rates: Vec<f64> = (0..9).map(|k| 1e-5 * 10f64.powf(k as f64 / 3.0)).collect();
    let sigma_ln = 0.05;
    let (mut in1, mut in3, trials) = (0usize, 0usize, 400usize);
    for seed in 0..trials as u64 {
        let mut rng = Pcg64::seed_from_u64(100 + seed);
        let y: Vec<f64> = rates
            .iter()
            .map(|x| 180.0 * x * x * (sigma_ln * gauss(&mut rng)).exp())
            .collect();
        let err: Vec<f64> = y.iter().map(|v| sigma_ln * v).collect();
        let fit = bagnold_fit(&rates, &y, Some(&err)).unwrap();
        assert_eq!(fit.error_scaling, ErrorScaling::Absolute);
        let zb = (fit.exponent - 2.0) / fit.exponent_error;
        let za = (fit.ln_prefactor - 180f64.ln()) / fit.ln_prefactor_error;
        in1 += usize::from(zb.abs() <= 1.0) + usize::from(za.abs() <= 1.0);
        in3 += usize::from(zb.abs() <= 3.0) + usize::from(za.abs() <= 3.0);
        if seed < 5 {
            // every one of the first fixed seeds within 3σ
            assert!(zb.abs() < 3.0 && za.abs() < 3.0, "seed {seed}: {fit:?}");
        }
    }
    // the errors are calibrated: ≈ 68% of estimates within 1σ (the two parameters are correlated, so the binomial band is widened to ±0.08),
    // ≈ 99.7% within 3σ
    let f1 = in1 as f64 / (2 * trials) as f64;
    let f3 = in3 as f64 / (2 * trials) as f64;
    assert!((0.60..=0.76).contains(&f1), "within 1σ: {f1}");
    assert!(f3 >= 0.99, "within 3σ: {f3}");
}

#[test]
fn power_law_exact_data_and_errors() {
    let x = [1e-4, 3e-4, 1e-3, 3e-3];
    let y: Vec<f64> = x.iter().map(|v: &f64| 62.0 * v.powf(2.0)).collect();
    let fit = power_law_fit(&x, &y, None).unwrap();
    // exact data: round-off of logs of O(1e-8) numbers
    assert_relative_eq!(fit.prefactor, 62.0, max_relative = 1e-10);
    assert_relative_eq!(fit.exponent, 2.0, max_relative = 1e-12);
    assert!(fit.exponent_error < 1e-10);
    assert_eq!(fit.degrees_of_freedom, 2);
    assert_relative_eq!(fit.evaluate(2e-3), 62.0 * 4e-6, max_relative = 1e-10);
    assert!(matches!(
        power_law_fit(&x[..2], &y[..2], None),
        Err(AnalysisError::TooFewPoints { needed: 3, .. })
    ));
    assert!(matches!(
        power_law_fit(&[1.0, -1.0, 2.0], &[1.0, 1.0, 1.0], None),
        Err(AnalysisError::InvalidValue { index: 1, .. })
    ));
    assert!(matches!(
        power_law_fit(&[2.0, 2.0, 2.0], &[1.0, 2.0, 3.0], None),
        Err(AnalysisError::SingularFit { .. })
    ));
    assert!(matches!(
        power_law_fit(&x, &y[..3], None),
        Err(AnalysisError::LengthMismatch { .. })
    ));
}

#[test]
fn prefactor_at_fixed_exponent() {
    // τ/k_n = 62 (γ̇ t_col)^2 with 3% log-normal scatter: A within 3σ on fixed seeds, and
    // the error is the Gaussian one, σ_ln/√n, exactly (absolute errors, one parameter).
    let rates: Vec<f64> = (0..6).map(|k| 1e-4 * 2f64.powi(k)).collect();
    for seed in 0..5 {
        let mut rng = Pcg64::seed_from_u64(500 + seed);
        let y: Vec<f64> = rates
            .iter()
            .map(|x| 62.0 * x * x * (0.03 * gauss(&mut rng)).exp())
            .collect();
        let err: Vec<f64> = y.iter().map(|v| 0.03 * v).collect();
        let fit = power_law_prefactor_fit(&rates, &y, Some(&err), 2.0).unwrap();
        // a mean of six numbers: round-off only
        assert_relative_eq!(
            fit.ln_prefactor_error,
            0.03 / 6f64.sqrt(),
            max_relative = 1e-12
        );
        assert!((fit.ln_prefactor - 62f64.ln()).abs() < 3.0 * fit.ln_prefactor_error);
        let unweighted = power_law_prefactor_fit(&rates, &y, None, 2.0).unwrap();
        assert_eq!(unweighted.degrees_of_freedom, 5);
    }
    assert!(power_law_prefactor_fit(&[1.0], &[2.0], None, 2.0).is_err());
    assert!(power_law_prefactor_fit(&[1.0], &[2.0], Some(&[0.1]), f64::NAN).is_err());
}

fn relaxation_data(offset: f64, sigma: f64, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = Pcg64::seed_from_u64(seed);
    let t: Vec<f64> = (0..200).map(|k| 3.0 * k as f64).collect();
    let p = t
        .iter()
        .map(|t| offset + 3e-4 * (-t / 120.0).exp() + sigma * gauss(&mut rng))
        .collect();
    (t, p)
}

#[test]
fn relaxation_recovers_exact_parameters() {
    let tc = collision_time(17e6);
    assert_relative_eq!(tc, 2.4254e-4, max_relative = 1e-4);
    let (t, p) = relaxation_data(0.0, 0.0, 0);
    let fit = relaxation_fit(&t, &p, None, &RelaxationSettings::default()).unwrap();
    // noise-free data: LM converges to round-off
    assert_relative_eq!(fit.relaxation_time, 120.0, max_relative = 1e-8);
    assert_relative_eq!(fit.amplitude, 3e-4, max_relative = 1e-8);
    assert_relative_eq!(fit.rate_tcol, tc / 120.0, max_relative = 1e-8);
    assert_eq!(fit.offset, None);

    let (t, p) = relaxation_data(1e-5, 0.0, 0);
    let settings = RelaxationSettings {
        model: RelaxationModel::WithOffset,
        ..RelaxationSettings::default()
    };
    let fit = relaxation_fit(&t, &p, None, &settings).unwrap();
    assert_relative_eq!(fit.relaxation_time, 120.0, max_relative = 1e-7);
    assert_relative_eq!(fit.offset.unwrap(), 1e-5, max_relative = 1e-6);
    assert_relative_eq!(fit.evaluate(60.0), p[20], max_relative = 1e-8);

    // shifted time origin: the amplitude is the decaying part at the first sample
    let t2: Vec<f64> = t.iter().map(|t| t + 1000.0).collect();
    let fit2 = relaxation_fit(&t2, &p, None, &settings).unwrap();
    assert_eq!(fit2.time_origin, 1000.0);
    assert_relative_eq!(fit2.relaxation_time, 120.0, max_relative = 1e-7);

    assert!(matches!(
        relaxation_fit(&t[..2], &p[..2], None, &RelaxationSettings::default()),
        Err(AnalysisError::TooFewPoints { needed: 3, .. })
    ));
    assert!(matches!(
        relaxation_fit(
            &[0.0, 2.0, 1.0, 3.0],
            &[4.0, 3.0, 2.0, 1.0],
            None,
            &settings
        ),
        Err(AnalysisError::InvalidValue { index: 2, .. })
    ));
    assert!(matches!(
        relaxation_fit(&t, &vec![0.0; t.len()], None, &settings),
        Err(AnalysisError::SingularFit { .. })
    ));
}

#[test]
fn relaxation_recovers_noisy_parameters_within_errors() {
    let sigma = 6e-6; // 2% of the initial amplitude
    let trials = 200;
    for (model, offset) in [
        (RelaxationModel::PureExponential, 0.0),
        (RelaxationModel::WithOffset, 2e-5),
    ] {
        let settings = RelaxationSettings {
            model,
            ..RelaxationSettings::default()
        };
        let (mut in1, mut in3) = (0usize, 0usize);
        for seed in 0..trials {
            let (t, p) = relaxation_data(offset, sigma, 1000 + seed);
            let err = vec![sigma; t.len()];
            // with the known errors (absolute covariance) and without (residual variance)
            let weighted = relaxation_fit(&t, &p, Some(&err), &settings).unwrap();
            let plain = relaxation_fit(&t, &p, None, &settings).unwrap();
            assert_eq!(plain.error_scaling, ErrorScaling::ResidualVariance);
            for fit in [&weighted, &plain] {
                let z = (fit.relaxation_time - 120.0) / fit.relaxation_time_error;
                let za = (fit.amplitude - 3e-4) / fit.amplitude_error;
                in1 += usize::from(z.abs() <= 1.0) + usize::from(za.abs() <= 1.0);
                in3 += usize::from(z.abs() <= 3.0) + usize::from(za.abs() <= 3.0);
                if seed < 5 {
                    assert!(z.abs() < 3.0 && za.abs() < 3.0, "seed {seed}: {fit:?}");
                }
                // t_col/τ_r carries the same relative error as τ_r
                assert_relative_eq!(
                    fit.rate_tcol_error / fit.rate_tcol,
                    fit.relaxation_time_error / fit.relaxation_time,
                    max_relative = 1e-9
                );
            }
        }
        let f1 = in1 as f64 / (4 * trials) as f64;
        let f3 = in3 as f64 / (4 * trials) as f64;
        // ≈ 68% within 1σ (band ±0.08: the parameters of one fit are correlated), ≈ 99.7% within 3σ
        assert!((0.60..=0.76).contains(&f1), "{model:?}: within 1σ {f1}");
        assert!(f3 >= 0.99, "{model:?}: within 3σ {f3}");
    }
}
