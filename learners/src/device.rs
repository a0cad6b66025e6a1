//! Which device the networks run on: candle's CUDA device when built with the `cuda` feature and
//! a GPU exists, else the CPU (the default, with the fused kernels).

use candle_core::Device;

use crate::error::Result;

/// CUDA device 0 when available (feature `cuda`), else the CPU.
pub fn default_device() -> Result<Device> {
    #[cfg(feature = "cuda")]
    {
        Ok(Device::cuda_if_available(0)?)
    }
    #[cfg(not(feature = "cuda"))]
    {
        Ok(Device::Cpu)
    }
}

/// Bytes in a GiB, for messages.
pub const GIB: f64 = (1u64 << 30) as f64;

/// Memory the system can give this process now (`MemAvailable` of `/proc/meminfo`), `None`
/// where it does not say; sizes checked against it fail early instead of swapping or aborting.
pub fn available_memory_bytes() -> Option<u64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}
