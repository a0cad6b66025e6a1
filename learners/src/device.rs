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
