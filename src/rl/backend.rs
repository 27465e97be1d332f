//! The one place that chooses where tensors live.
//!
//! Everything runs on burn's Flex CPU backend. It is built here without its `rayon` feature, so
//! each tensor operation runs on the calling thread; parallelism comes from our own worker
//! threads (rollouts: one inference model per worker; updates: one gradient shard per worker).

use burn::tensor::Device;

/// Device for inference (rollouts, [`LoadedPolicy`](super::checkpoint::LoadedPolicy)).
pub fn device() -> Device {
    Device::flex()
}

/// Device for training: the inference device with autodiff.
pub fn train_device() -> Device {
    device().autodiff()
}

/// Resolves the `threads` setting: 0 means every available core.
pub fn resolve_threads(threads: usize) -> usize {
    if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    }
}

/// Keeps freed tensor buffers in the process heap instead of returning them to the OS.
///
/// Flex allocates a fresh buffer for every tensor. With glibc's defaults, buffers above 128 KiB
/// are `mmap`ed and unmapped on free, so every large tensor costs page faults: measured, a
/// conv-net update at minibatch 1024 spent ~25% of its time in the kernel, and the MLP update
/// at 4096 ran 1.3-1.5x slower. Raising the mmap and trim thresholds removes that. This is a
/// process-wide allocator setting (glibc only; elsewhere a no-op); it is applied once, by
/// [`train`](super::train::train) and the benchmark.
pub fn tune_allocator() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        #[cfg(all(target_os = "linux", target_env = "gnu"))]
        {
            // From glibc's <malloc.h>.
            const M_TRIM_THRESHOLD: i32 = -1;
            const M_MMAP_THRESHOLD: i32 = -3;
            unsafe extern "C" {
                fn mallopt(param: i32, value: i32) -> i32;
            }
            // SAFETY: mallopt only changes allocator tuning parameters; it is thread-safe.
            unsafe {
                mallopt(M_MMAP_THRESHOLD, 32 << 20);
                mallopt(M_TRIM_THRESHOLD, 512 << 20);
            }
        }
    });
}
