//! The tanh every policy forward computes: the trainer's (`rl::activation`) and the
//! runtime's ([`crate::policy::net`]), so both give the same actions.

/// `tanh(x)` to within 4e-7, as Eigen's `generic_fast_tanh_float`: a 13/6 odd rational
/// polynomial on `[-7.9, 7.9]` (beyond, `tanh` is 1 in f32).
#[inline(always)]
#[allow(clippy::excessive_precision)] // Eigen's coefficients, as published
pub fn fast_tanh(x: f32) -> f32 {
    let x = x.clamp(-7.905_311, 7.905_311);
    let x2 = x * x;
    let p = -2.760_768_5e-16_f32;
    let p = p * x2 + 2.000_187_9e-13;
    let p = p * x2 - 8.604_671_5e-11;
    let p = p * x2 + 5.122_297e-8;
    let p = p * x2 + 1.485_722_4e-5;
    let p = p * x2 + 6.372_619_3e-4;
    let p = p * x2 + 4.893_524_6e-3;
    let q = 1.198_258_4e-6_f32;
    let q = q * x2 + 1.185_347_1e-4;
    let q = q * x2 + 2.268_434_6e-3;
    let q = q * x2 + 4.893_525e-3;
    (x * p) / q
}
