// SPDX-License-Identifier: MIT OR Apache-2.0
//! Straight-line f64 code compiled a second time with AVX enabled, chosen at run time: the same
//! operations in the same order (no fused multiply-add, so the same bits), in VEX's
//! three-operand encoding, which needs no register copies before each SSE2 two-operand
//! instruction. For small dense solves (the pose refinement's damped step) that is about a
//! third fewer instructions.

/// `work(arguments)`, compiled for AVX where the CPU has it (detected at run time, cached by
/// std), else as built. `work` must be inlined into this call for the AVX build to apply: pass
/// an `#[inline(always)]` function, not a closure (LLVM does not inline a closure into it).
/// The same holds inside `work`: a closure it calls, `bool::then`'s included, and the closure of
/// an array's `map` (which `core::array::try_map` calls) can stay out of line and run in the
/// baseline build; the pose solver writes them out (measured with callgrind: 13 `try_map` calls
/// a refined pose, about 830 instructions).
///
/// `work` is inlined because LLVM sees the one function pointer `run_avx::<A, R>` is ever
/// called with. Two functions of the same argument and result types would share that
/// `run_avx` and be called through the pointer, in their baseline builds (measured: the pose
/// solver split into one function a method, both of the same types, lost its AVX build and ran
/// 20 % more instructions). Give each function its own argument type. (Passing the function as
/// a type parameter instead does not help: LLVM then leaves its `FnOnce::call_once` out of
/// line.)
#[inline(always)]
pub fn with_avx<A, R>(work: fn(A) -> R, arguments: A) -> R {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx") {
        // SAFETY: `run_avx` only enables AVX for the code it compiles, and the CPU has AVX
        // (checked just above). `work` itself is safe code.
        return unsafe { run_avx(work, arguments) };
    }
    work(arguments)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn run_avx<A, R>(work: fn(A) -> R, arguments: A) -> R {
    work(arguments)
}
