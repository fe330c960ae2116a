//! The allocator's fast path: the precomputed unconstrained optimum `u_offset + K v`, used
//! when it lies inside the box, and the fallback for a demand that is not finite.

use super::super::{
    ActiveSet, Allocation, AllocationStatus, AllocatorData, BoundState, Bounds, WRENCH,
};
use super::finish;
use super::kernels::{get, sanitise, set};
use crate::real::Real;
use crate::unroll::count;

/// The unconstrained optimum and the sanitised box, or the finished allocation when no
/// iteration is needed (the optimum is inside the box, or the demand is not finite).
pub(super) enum FastPath<const N: usize, T> {
    /// Done: the result and the (reset) active set it leaves.
    Done(Allocation<N, T>),
    /// The active set must run: the unconstrained `u` and the sanitised bounds `lo`, `hi`.
    Iterate {
        /// Unconstrained optimum, rad^2/s^2.
        u: [T; N],
        /// Sanitised lower bounds.
        lo: [T; N],
        /// Sanitised upper bounds.
        hi: [T; N],
    },
}

#[inline(always)]
pub(super) fn fast_path<const N: usize, T: Real>(
    data: &AllocatorData<N, T>,
    demand: &[T; WRENCH],
    bounds: &Bounds<N, T>,
    warm: &mut ActiveSet<N>,
) -> FastPath<N, T> {
    // Fast path: the precomputed unconstrained optimum, checked against the (sanitised) box.
    let mut u = data.u_offset;
    let mut lo = [T::ZERO; N];
    let mut hi = [T::ZERO; N];
    let mut inside = true;
    for i in 0..count::<N>() {
        let mut ui = get(&u, i);
        if let Some(gain) = data.wrench_gain.get(i) {
            for (g, v) in gain.iter().zip(demand.iter()) {
                ui += *g * *v;
            }
        }
        let (l, h) = sanitise(get(&bounds.lo, i), get(&bounds.hi, i));
        inside &= ui >= l && ui <= h;
        set(&mut u, i, ui);
        set(&mut lo, i, l);
        set(&mut hi, i, h);
    }
    if inside {
        // Every rotor free, which any remembered optimum leaves a cold start: only the states
        // are written.
        warm.state = [BoundState::Free; N];
        return FastPath::Done(finish(
            data,
            demand,
            u,
            *warm,
            AllocationStatus::Unconstrained,
            0,
        ));
    }
    // A non-finite demand never passes the box check above: each u picks up gain * v for
    // every component, and a non-finite v makes that NaN (0 * inf) or infinite.
    if !demand.iter().all(|v| v.is_finite()) {
        let mut u = [T::ZERO; N];
        for i in 0..count::<N>() {
            let (l, h) = sanitise(get(&bounds.lo, i), get(&bounds.hi, i));
            set(
                &mut u,
                i,
                (get(&data.x_pref, i) * get(&data.u_scale, i)).clamp_to(l, h),
            );
        }
        *warm = ActiveSet::new();
        let mut out = finish(
            data,
            &[T::ZERO; WRENCH],
            u,
            *warm,
            AllocationStatus::InvalidDemand,
            0,
        );
        out.unallocated = [T::ZERO; WRENCH];
        return FastPath::Done(out);
    }

    FastPath::Iterate { u, lo, hi }
}
