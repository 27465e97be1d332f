//! A fast tanh with an exact-forward custom gradient.
//!
//! Measured on this machine, burn-flex's `tanh` (libm `tanhf`, and autodiff recomputes it in
//! the backward pass) took ~70% of a 2x32 MLP PPO update. Here the forward value is computed
//! on the host with a vectorizable rational approximation (max error 4e-7 against `f32::tanh`)
//! and the gradient is attached with the identity
//!
//! ```text
//! y = (x - detach(x)) * detach(1 - t^2) + detach(t),   t = tanh(x)
//! ```
//!
//! whose value is exactly `t` (because `x - detach(x)` is exactly zero) and whose derivative
//! is `1 - t^2`. Autodiff then only records a subtraction, a multiplication and an addition.

use burn::prelude::*;

pub use crate::policy::fast_tanh::fast_tanh;

/// Element-wise [`fast_tanh`] of a tensor, differentiable when `x` is tracked.
pub fn tanh<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    let shape = x.shape();
    let device = x.device();
    let mut t = x.to_data().try_into_vec::<f32>().expect("f32 tensor");
    t.iter_mut().for_each(|v| *v = fast_tanh(*v));
    if !x.is_tracked() {
        return Tensor::from_data(TensorData::new(t, shape), &device);
    }
    let slope: Vec<f32> = t.iter().map(|t| 1.0 - t * t).collect();
    let t = Tensor::from_data(TensorData::new(t, shape.clone()), &device);
    let slope = Tensor::from_data(TensorData::new(slope, shape), &device);
    (x.clone() - x.detach()) * slope + t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_tanh_is_accurate() {
        let mut max_err = 0f32;
        for i in -120_000..120_000 {
            let x = i as f32 * 1e-4;
            max_err = max_err.max((fast_tanh(x) - x.tanh()).abs());
        }
        assert!(max_err < 1e-6, "max error {max_err}");
        assert_eq!(fast_tanh(100.0), 1.0);
        assert_eq!(fast_tanh(-100.0), -1.0);
    }

    #[test]
    fn gradient_is_one_minus_tanh_squared() {
        let device = crate::rl::backend::train_device();
        let x: Tensor<1> = Tensor::from_data(
            TensorData::new(vec![-2.0f32, -0.3, 0.0, 0.7, 3.0], [5]),
            &device,
        )
        .require_grad();
        let y = tanh(x.clone());
        let values = y.to_data().try_into_vec::<f32>().unwrap();
        let grads = y.sum().backward();
        let g = x
            .grad(&grads)
            .unwrap()
            .into_data()
            .try_into_vec::<f32>()
            .unwrap();
        for (i, &xi) in [-2.0f32, -0.3, 0.0, 0.7, 3.0].iter().enumerate() {
            assert_eq!(values[i], fast_tanh(xi));
            let want = 1.0 - xi.tanh().powi(2);
            assert!((g[i] - want).abs() < 1e-5, "x={xi}: {} vs {want}", g[i]);
        }
    }
}
