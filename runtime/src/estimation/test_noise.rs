//! The estimators' tests' deterministic noise: an LCG summed twelve times, about unit
//! variance, identical on every platform.

/// A seeded noise source.
pub(crate) struct Noise(pub(crate) u32);

impl Noise {
    /// Uniform in `[-0.5, 0.5)`.
    pub(crate) fn uniform(&mut self) -> f32 {
        self.0 = self.0.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        (self.0 >> 8) as f32 / (1u32 << 24) as f32 - 0.5
    }

    /// Approximately standard normal (sum of twelve uniforms).
    pub(crate) fn gauss(&mut self) -> f32 {
        (0..12).map(|_| self.uniform()).sum()
    }
}
