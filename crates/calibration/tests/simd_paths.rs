//! The AVX2 and baseline kernels give bit-identical training results. The choice is the
//! trainer's own, so both run side by side in one process.

use tg_calibration::{avx2_available, Mlp, Optimizer, Simd, Trainer};

fn train_once(simd: Simd) -> Vec<u64> {
    let sizes = [5, 19, 13, 3];
    let mut mlp = Mlp::new(&sizes, 3).unwrap();
    let x: Vec<f64> = (0..300 * 5)
        .map(|k| ((k * 7919) % 1000) as f64 / 500.0 - 1.0)
        .collect();
    let y: Vec<f64> = (0..300 * 3).map(|k| (k as f64 * 0.37).sin()).collect();
    let mut trainer = Trainer::new(&mlp, Optimizer::default(), 20, 9)
        .unwrap()
        .with_simd(simd);
    assert_eq!(trainer.simd(), simd);
    for _ in 0..3 {
        trainer.epoch(&mut mlp, &x, &y).unwrap();
    }
    let mut out = vec![0.0; 300 * 3];
    mlp.forward_batch(&x, &mut out).unwrap();
    mlp.params()
        .iter()
        .chain(&out)
        .map(|v| v.to_bits())
        .collect()
}

#[test]
fn avx2_and_baseline_kernels_agree_bit_for_bit() {
    let with = Simd::Auto.uses_avx2();
    assert_eq!(with, avx2_available());
    assert!(!Simd::Baseline.uses_avx2());
    let a = train_once(Simd::Auto);
    let b = train_once(Simd::Baseline);
    assert_eq!(a, b, "AVX2 active: {with}");
    if !with {
        eprintln!("note: this CPU has no AVX2, both runs used the baseline kernels");
    }
}
