//! The stack's high-water mark: how deep the stack has ever been since
//! boot.
//!
//! cortex-m-rt's `paint-stack` feature fills all of the stack's RAM, from
//! `_stack_end` (just above `.bss` and `.uninit`) up to `_stack_start`
//! (the top of RAM, where the stack begins and grows down), with
//! [`cortex_m_rt::STACK_PAINT_VALUE`] before `main` runs. Whatever the
//! stack has used since is overwritten, so the lowest word that no longer
//! holds the paint marks the deepest point: [`peak_bytes`] scans up to it.
//! (A word the program happened to write with the paint value itself
//! would hide up to 4 bytes; the measure is a lower bound to that.)
//!
//! The HIL node reports it in `Stats` (`HilNode::set_stack_probe`). The
//! board builds its node once at boot, by value (`HilNode::new` returns
//! the whole particle arrays, hundreds of kilobytes, before they are moved
//! into their static), which would scrub the paint far deeper than
//! anything the node does afterwards: so `main` measures that
//! ([`peak_bytes`], printed at boot) and then [`repaint`]s everything
//! below its stack pointer, and the mark the host reads is that of the
//! running node (`main`'s own frame included).

use cortex_m_rt::STACK_PAINT_VALUE;

extern "C" {
    /// The lowest address of the stack's RAM (cortex-m-rt's linker script).
    static _stack_end: u32;
    /// One past the highest address of the stack: its initial pointer.
    static _stack_start: u32;
}

/// Paints the stack again below the current stack pointer (less a small
/// margin for this function's own use), so that [`peak_bytes`] measures
/// from now on. Call it from thread mode before interrupts are enabled.
#[inline(never)]
pub fn repaint() {
    let bottom = core::ptr::addr_of!(_stack_end).cast_mut();
    // Leave the words just below the stack pointer alone: whatever this
    // function (not inlined) may still push.
    let sp = cortex_m::register::msp::read() as usize - 64;
    let words = sp.saturating_sub(bottom as usize) / 4;
    for i in 0..words {
        #[allow(unsafe_code)]
        // SAFETY: `bottom + i` lies below the stack pointer less a margin,
        // in RAM the linker reserves for the stack, which nothing uses
        // there (one core, no interrupts enabled yet, and every frame live
        // now is above the stack pointer); word-aligned (`_stack_end` is,
        // the linker script asserts).
        unsafe {
            bottom.add(i).write_volatile(STACK_PAINT_VALUE)
        };
    }
}

/// Bytes of stack in use at its deepest since boot (or since the last
/// [`repaint`]): from the top of the stack down to the lowest word that
/// lost its paint.
pub fn peak_bytes() -> u32 {
    let bottom = core::ptr::addr_of!(_stack_end);
    let top = core::ptr::addr_of!(_stack_start);
    let words = (top as usize - bottom as usize) / 4;
    let mut untouched = 0;
    while untouched < words {
        #[allow(unsafe_code)]
        // SAFETY: `bottom + untouched` lies in `_stack_end.._stack_start`,
        // RAM the linker reserves for the stack (word-aligned, as the
        // linker script asserts); reading it races with nothing (one core,
        // and the words below the stack pointer are not in use); a volatile
        // read, because the compiler cannot know the start-up code painted it.
        let word = unsafe { bottom.add(untouched).read_volatile() };
        if word != STACK_PAINT_VALUE {
            break;
        }
        untouched += 1;
    }
    ((words - untouched) * 4) as u32
}
