//! The instruction set the hot loops run on, chosen at run time (docs/physics.md §4): a worker
//! runs on machines the build did not know. The crossing's time loop and the road's pruned FFT
//! are compiled twice, for the baseline x86-64 instruction set and with AVX2, and [`Isa::run`]
//! picks the copy. Neither copy uses fused multiply-add, so both give the same bits (tested).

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

/// Code that [`Isa::run`] runs compiled for the chosen instruction set: its `run` is inlined into
/// each set's copy, so it must be `#[inline(always)]`.
pub(crate) trait Kernel {
    /// What the code computes.
    type Output;
    /// Runs the code.
    fn run(self) -> Self::Output;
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

    /// Every instruction set this CPU can run the hot loops on, baseline first.
    pub fn available() -> Vec<Isa> {
        let mut all = vec![Isa::BASELINE];
        if Isa::detect() != Isa::BASELINE {
            all.push(Isa::detect());
        }
        all
    }

    /// Runs `kernel` compiled for this instruction set; every set gives the same bits.
    #[inline(always)]
    pub(crate) fn run<K: Kernel>(self, kernel: K) -> K::Output {
        match self.0 {
            IsaKind::Baseline => kernel.run(),
            // SAFETY: an `Isa` holds AVX2 only when `Isa::detect` found it on this CPU.
            #[cfg(target_arch = "x86_64")]
            IsaKind::Avx2 => unsafe { run_avx2(kernel) },
        }
    }
}

/// `kernel` compiled with AVX2 (and without FMA: the same operations as the baseline).
///
/// # Safety
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn run_avx2<K: Kernel>(kernel: K) -> K::Output {
    kernel.run()
}
