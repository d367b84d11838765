//! The instruction set the hot loops run on, chosen at run time (docs/physics.md §4): a worker
//! runs on machines the build did not know. The crossing's time loop and the road's pruned FFT
//! are compiled twice, for the baseline x86-64 instruction set and with AVX2, and run the copy of
//! the [`Isa`] they are given. Neither copy uses fused multiply-add, so both give the same bits
//! (tested).

/// An instruction set the hot loops are compiled for. A set beyond the baseline comes only from
/// [`Isa::detect`], which offers AVX2 only when the CPU reports it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Isa(IsaKind);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum IsaKind {
    Baseline,
    #[cfg(target_arch = "x86_64")]
    Avx2,
}

impl Isa {
    /// The build's baseline instruction set (SSE2 on x86-64): always available.
    pub const BASELINE: Isa = Isa(IsaKind::Baseline);

    /// The widest instruction set this CPU offers of those the hot loops are compiled for.
    pub fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            return Isa(IsaKind::Avx2);
        }
        Isa::BASELINE
    }

    /// Whether this is the AVX2 set (which code compiled for it may then use).
    pub(crate) fn is_avx2(self) -> bool {
        self != Isa::BASELINE
    }

    /// Every instruction set this CPU can run the hot loops on, baseline first (the tests run
    /// each of them and compare).
    #[cfg(test)]
    pub(crate) fn available() -> Vec<Isa> {
        let mut all = vec![Isa::BASELINE];
        if Isa::detect() != Isa::BASELINE {
            all.push(Isa::detect());
        }
        all
    }
}
