//! The network's forward pass against a naive reference, and its gradients against central
//! finite differences, on widths that exercise every tile shape of the kernels (16-, 8-, 4-wide
//! tiles, single-column tails, partial row panels).

use tg_calibration::{Mlp, Optimizer, Trainer};

/// A plain triple loop over the PyTorch-layout weights: y = W x + b, ReLU between layers.
fn reference_forward(mlp: &Mlp, x: &[f64]) -> Vec<f64> {
    let mut h = x.to_vec();
    for l in 0..mlp.n_layers() {
        let (n_in, n_out) = (mlp.sizes()[l], mlp.sizes()[l + 1]);
        let w = mlp.torch_weight(l);
        let b = mlp.bias(l);
        let mut y = vec![0.0; n_out];
        for o in 0..n_out {
            let mut s = b[o];
            for i in 0..n_in {
                s += w[o * n_in + i] * h[i];
            }
            y[o] = if l + 1 < mlp.n_layers() {
                s.max(0.0)
            } else {
                s
            };
        }
        h = y;
    }
    h
}

fn reference_loss(mlp: &Mlp, x: &[f64], y: &[f64]) -> f64 {
    let (ni, no) = (mlp.n_inputs(), mlp.n_outputs());
    let rows = x.len() / ni;
    let mut total = 0.0;
    for r in 0..rows {
        let out = reference_forward(mlp, &x[r * ni..(r + 1) * ni]);
        for o in 0..no {
            total += (out[o] - y[r * no + o]).powi(2);
        }
    }
    total / (rows * no) as f64
}

fn data(rows: usize, ni: usize, no: usize, salt: usize) -> (Vec<f64>, Vec<f64>) {
    let f = |k: usize| ((k * 7919 + salt * 104_729) % 2003) as f64 / 1001.5 - 1.0;
    let x = (0..rows * ni).map(f).collect();
    let y = (0..rows * no).map(|k| f(k + 50_000)).collect();
    (x, y)
}

#[test]
fn forward_matches_naive_reference_for_every_tile_shape() {
    for (sizes, rows) in [
        (vec![5, 19, 13, 2], 7),
        (vec![2, 32, 32, 1], 20),
        (vec![18, 64, 64, 6], 9),
        (vec![3, 4, 1], 1),
        (vec![1, 1], 5),
    ] {
        let mlp = Mlp::new(&sizes, 42).unwrap();
        let (ni, no) = (sizes[0], sizes[sizes.len() - 1]);
        let (x, _) = data(rows, ni, no, 1);
        let mut batched = vec![0.0; rows * no];
        mlp.forward_batch(&x, &mut batched).unwrap();
        let mut scratch = vec![0.0; mlp.scratch_len()];
        for r in 0..rows {
            let reference = reference_forward(&mlp, &x[r * ni..(r + 1) * ni]);
            let mut single = vec![0.0; no];
            mlp.forward(&x[r * ni..(r + 1) * ni], &mut single, &mut scratch)
                .unwrap();
            for o in 0..no {
                let tol = 1e-12 * (1.0 + reference[o].abs());
                assert!(
                    (single[o] - reference[o]).abs() < tol,
                    "{sizes:?} row {r}: {} vs {}",
                    single[o],
                    reference[o]
                );
                // Single-sample and batched inference sum in the same order: identical bits.
                assert_eq!(
                    single[o].to_bits(),
                    batched[r * no + o].to_bits(),
                    "{sizes:?} row {r} out {o}"
                );
            }
        }
    }
}

#[test]
fn gradients_match_central_finite_differences() {
    for (sizes, rows) in [
        (vec![5, 19, 13, 2], 7),
        (vec![2, 32, 32, 1], 20),
        (vec![6, 9, 3], 4),
    ] {
        let mlp = Mlp::new(&sizes, 7).unwrap();
        let (ni, no) = (sizes[0], sizes[sizes.len() - 1]);
        let (x, y) = data(rows, ni, no, 3);
        let mut trainer = Trainer::new(&mlp, Optimizer::default(), rows, 0).unwrap();
        let (loss, grad) = trainer.loss_and_gradient(&mlp, &x, &y).unwrap();
        let grad = grad.to_vec();
        let loss_ref = reference_loss(&mlp, &x, &y);
        assert!(
            (loss - loss_ref).abs() < 1e-12 * (1.0 + loss_ref),
            "loss {loss} vs reference {loss_ref}"
        );
        let scale = grad.iter().fold(0.0_f64, |m, g| m.max(g.abs()));
        assert!(scale > 1e-3, "degenerate test: all gradients ~0");
        let h = 1e-6;
        let mut worst = 0.0_f64;
        for p in 0..grad.len() {
            let mut plus = mlp.clone();
            plus.params_mut()[p] += h;
            let mut minus = mlp.clone();
            minus.params_mut()[p] -= h;
            let fd = (reference_loss(&plus, &x, &y) - reference_loss(&minus, &x, &y)) / (2.0 * h);
            worst = worst.max((fd - grad[p]).abs() / scale);
        }
        assert!(
            worst < 1e-6,
            "{sizes:?}: worst relative gradient error {worst:e}"
        );
    }
}

#[test]
fn torch_layout_round_trips_through_params() {
    let mlp = Mlp::new(&[3, 5, 2], 1).unwrap();
    let weights: Vec<Vec<f64>> = (0..2).map(|l| mlp.torch_weight(l)).collect();
    let biases: Vec<Vec<f64>> = (0..2).map(|l| mlp.bias(l).to_vec()).collect();
    let w: Vec<&[f64]> = weights.iter().map(Vec::as_slice).collect();
    let b: Vec<&[f64]> = biases.iter().map(Vec::as_slice).collect();
    let again = Mlp::from_torch_layers(&[3, 5, 2], &w, &b).unwrap();
    assert_eq!(again, mlp);
    // PyTorch's weight [out, in]: element (o, i) is the weight from input i to output o.
    let mut probe = Mlp::zeros(&[2, 1]).unwrap();
    probe.set_torch_layer(0, &[0.0, 1.0], &[0.5]).unwrap();
    let mut y = [0.0];
    probe
        .forward(&[10.0, 3.0], &mut y, &mut vec![0.0; probe.scratch_len()])
        .unwrap();
    assert_eq!(y[0], 3.5);
    assert!(Mlp::from_torch_layers(&[3, 5, 2], &w[..1], &b[..1]).is_err());
    assert!(probe.set_torch_layer(0, &[1.0], &[0.0]).is_err());
    assert!(Mlp::new(&[3], 0).is_err());
    assert!(Mlp::new(&[3, 0, 1], 0).is_err());
}
