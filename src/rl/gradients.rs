//! One minibatch step: the loss's gradients computed in row chunks on the worker threads,
//! summed in chunk order, clipped to a global norm, and the optimizer's step.

use std::ops::Range;

use burn::module::{ModuleVisitor, Param};
use burn::optim::{GradientsParams, ModuleOptimizer};
use burn::prelude::*;

use super::backend;
use super::loss::chunk_gradients;
use super::loss::{LossCoefs, LossStats, Minibatch};
use super::networks::ActorCritic;

/// Sums every parameter's gradient over the chunks (in chunk order) and its squared L2 norm.
struct SumGradients<'a> {
    parts: &'a mut [GradientsParams],
    sum: GradientsParams,
    squared_norm: f64,
}

impl ModuleVisitor for SumGradients<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let mut total: Option<Tensor<D>> = None;
        for part in self.parts.iter_mut() {
            if let Some(g) = part.remove::<D>(param.id) {
                total = Some(match total {
                    None => g,
                    Some(t) => t + g,
                });
            }
        }
        if let Some(t) = total {
            self.squared_norm += t.clone().square().sum().into_scalar::<f32>() as f64;
            self.sum.register(param.id, t);
        }
    }
}

/// Multiplies every gradient by `factor`.
struct ScaleGradients<'a> {
    grads: &'a mut GradientsParams,
    factor: f32,
}

impl ModuleVisitor for ScaleGradients<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.remove::<D>(param.id) {
            self.grads.register(param.id, g.mul_scalar(self.factor));
        }
    }
}

/// How a minibatch is cut into chunks. Conv nets: chunks of <= 256 rows (measured: larger
/// chunks fall out of cache and run 1.4x slower per sample). MLPs: one chunk up to 4096 rows
/// (each chunk has a fixed overhead). Chunks are spread over the threads only when each gets
/// enough rows to pay for the thread (measured: >= 128 rows for the conv net, >= 2048 for the
/// 2x32 MLP, below which two threads were slower than one).
pub fn chunk_ranges(rows: usize, has_encoder: bool, threads: usize) -> Vec<Range<usize>> {
    let (max_rows, min_rows_per_thread) = if has_encoder {
        (256, 128)
    } else {
        (4096, 2048)
    };
    let parallel = threads.min(rows / min_rows_per_thread);
    let chunks = rows.div_ceil(max_rows).max(parallel).max(1);
    (0..chunks)
        .map(|c| rows * c / chunks..rows * (c + 1) / chunks)
        .collect()
}

/// One gradient step on a minibatch: chunked (parallel) gradients, their sum, global-norm
/// clipping to `max_grad_norm`, an Adam step. Returns the updated model, the loss stats and
/// the gradient norm before clipping; on a non-finite loss or gradient, the untouched model
/// and what was non-finite.
#[allow(clippy::result_large_err)]
pub fn minibatch_step(
    model: ActorCritic,
    optim: &mut ModuleOptimizer,
    mb: &Minibatch,
    coefs: LossCoefs,
    max_grad_norm: f64,
    lr: f64,
    threads: usize,
) -> Result<(ActorCritic, LossStats, f64), (ActorCritic, String)> {
    let device = backend::train_device();
    let chunks = chunk_ranges(mb.len(), model.policy.encoder.is_some(), threads);
    let workers = threads.min(chunks.len()).max(1);
    let mut results: Vec<Option<(GradientsParams, LossStats)>> =
        (0..chunks.len()).map(|_| None).collect();
    if workers == 1 {
        for (c, range) in chunks.iter().enumerate() {
            results[c] = Some(chunk_gradients(&model, mb, range.clone(), coefs, &device));
        }
    } else {
        std::thread::scope(|s| {
            let handles: Vec<_> = (0..workers)
                .map(|w| {
                    // Each worker gets its own autodiff leaves (same ParamIds): burn-autodiff
                    // deadlocks when two threads record graphs on shared leaves.
                    let (model, chunks, device) = (model.valid().train(), &chunks, device.clone());
                    s.spawn(move || {
                        (w..chunks.len())
                            .step_by(workers)
                            .map(|c| {
                                (
                                    c,
                                    chunk_gradients(&model, mb, chunks[c].clone(), coefs, &device),
                                )
                            })
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            for h in handles {
                for (c, r) in h.join().expect("gradient worker panicked") {
                    results[c] = Some(r);
                }
            }
        });
    }
    let mut stats = LossStats::default();
    let mut parts = Vec::with_capacity(results.len());
    for (g, s) in results.into_iter().flatten() {
        stats += s;
        parts.push(g);
    }
    if !stats.loss.is_finite() {
        return Err((model, format!("loss ({})", stats.loss)));
    }
    let mut sum = SumGradients {
        parts: &mut parts,
        sum: GradientsParams::new(),
        squared_norm: 0.0,
    };
    model.visit(&mut sum);
    let (mut grads, norm) = (sum.sum, sum.squared_norm.sqrt());
    if !norm.is_finite() {
        return Err((model, format!("gradient (norm {norm})")));
    }
    // torch.nn.utils.clip_grad_norm_: scale by max_norm / (norm + 1e-6) when that is < 1.
    let clip = max_grad_norm / (norm + 1e-6);
    if clip < 1.0 {
        model.visit(&mut ScaleGradients {
            grads: &mut grads,
            factor: clip as f32,
        });
    }
    Ok((optim.step(lr, model, grads), stats, norm))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_cover_the_minibatch() {
        for (rows, enc, threads) in [
            (512, false, 2),
            (1024, true, 1),
            (100, false, 8),
            (4096, false, 1),
        ] {
            let c = chunk_ranges(rows, enc, threads);
            assert_eq!(c.first().unwrap().start, 0);
            assert_eq!(c.last().unwrap().end, rows);
            assert!(c.windows(2).all(|w| w[0].end == w[1].start));
        }
    }
}
