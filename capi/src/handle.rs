//! Handles: the table of live ones, and the wrappers that run every
//! exported function's body inside `catch_unwind`.

use std::ffi::CString;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::Mutex;

use crate::status::{c_string, panic_message, set_thread_error, Error};
use crate::ic_status::{self, *};

/// The start of every handle: `ic_last_error` reads it through any handle type.
#[repr(C)]
pub(crate) struct Header {
    pub(crate) magic: u64,
    pub(crate) poisoned: bool,
    pub(crate) error: CString,
}

#[repr(C)]
pub(crate) struct Handle<T> {
    pub(crate) header: Header,
    pub(crate) inner: T,
}

pub(crate) const MAGIC_TRAJOPT: u64 = 0x1c7a_0001_7a1e_c70f;
pub(crate) const MAGIC_MPC: u64 = 0x1c7a_0002_3bc0_0a11;
pub(crate) const MAGIC_SIM: u64 = 0x1c7a_0003_5113_0c0e;
pub(crate) const MAGIC_CONTROLLER: u64 = 0x1c7a_0004_c0e7_2011;

// `handle_mut` casts a slot to `Handle<P::Inner>` when its magic is P's, so
// no two kinds may share one.
const _: () = {
    let magics = [MAGIC_TRAJOPT, MAGIC_MPC, MAGIC_SIM, MAGIC_CONTROLLER];
    let mut i = 0;
    while i < magics.len() {
        let mut j = i + 1;
        while j < magics.len() {
            assert!(magics[i] != magics[j], "two handle kinds share a magic");
            j += 1;
        }
        i += 1;
    }
};

/// A kind of handle: the opaque C type, the state it owns, its magic.
///
/// # Safety
///
/// `MAGIC` is this kind's alone (one of the `MAGIC_*` above, which a
/// constant assertion keeps distinct): a slot with this magic is taken to
/// hold a `Handle<Self::Inner>`.
pub(crate) unsafe trait Opaque {
    type Inner;
    const MAGIC: u64;
    const NAME: &'static str;
}

/// Every live handle. The pointer a C caller holds is not an address but
/// a slot number and the slot's generation, so a stale pointer (freed,
/// then its memory reused by a new handle) is refused instead of reaching
/// the new handle: a second `free` of an old handle cannot release a new
/// one. Looking a handle up takes this lock once per call, without
/// allocating.
pub(crate) struct Table {
    slots: Vec<Slot>,
    vacant: Vec<usize>,
}

pub(crate) struct Slot {
    generation: u64,
    magic: u64,
    /// The boxed `Handle<T>` (its `Header` first), or null when vacant.
    header: *mut Header,
    drop_box: unsafe fn(*mut Header),
}

// SAFETY: the table never dereferences its pointers (it stores, finds and hands
// back boxes); every access to a handle's contents follows the C API's rule
// that one handle is used by one thread at a time.
unsafe impl Send for Table {}

pub(crate) static TABLE: Mutex<Table> = Mutex::new(Table { slots: Vec::new(), vacant: Vec::new() });

/// Slot numbers take the low 24 bits of a handle's value (plus one, so no
/// handle is NULL), the generation the bits above.
const SLOT_BITS: u32 = 24;

pub(crate) fn table() -> std::sync::MutexGuard<'static, Table> {
    TABLE.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// # Safety
///
/// `header` comes from `Box::into_raw` of a `Box<Handle<T>>` (this `T`)
/// and nothing uses it afterwards.
pub(crate) unsafe fn drop_handle<T>(header: *mut Header) {
    // SAFETY: by this function's contract, the box is a Handle<T> and ours to
    // drop (`Header` is its first field, so the cast back is exact).
    drop(unsafe { Box::from_raw(header as *mut Handle<T>) });
}

impl Table {
    // Generic over the kind, not over a magic and a type, so that a slot's
    // magic and its drop function always belong to the same `Handle<T>`.
    fn insert<P: Opaque>(&mut self, handle: Box<Handle<P::Inner>>) -> Option<usize> {
        let header = Box::into_raw(handle) as *mut Header;
        let slot = match self.vacant.pop() {
            Some(i) => i,
            None if self.slots.len() < (1 << SLOT_BITS) - 1 => {
                self.slots.push(Slot { generation: 0, magic: 0, header: std::ptr::null_mut(), drop_box: drop_handle::<P::Inner> });
                self.slots.len() - 1
            }
            None => {
                // SAFETY: `header` was made from a Box<Handle<P::Inner>> just
                // above and is stored nowhere.
                unsafe { drop_handle::<P::Inner>(header) };
                return None;
            }
        };
        let s = &mut self.slots[slot];
        s.generation = s.generation.wrapping_add(1) & (u64::MAX >> SLOT_BITS);
        s.magic = P::MAGIC;
        s.header = header;
        s.drop_box = drop_handle::<P::Inner>;
        Some(((s.generation as usize) << SLOT_BITS) | (slot + 1))
    }

    /// The handle behind `value` if it is live (and of kind `magic`, when given).
    pub(crate) fn find(&self, value: usize, magic: Option<u64>) -> Option<(usize, *mut Header)> {
        let slot = (value & ((1 << SLOT_BITS) - 1)).checked_sub(1)?;
        let generation = (value >> SLOT_BITS) as u64;
        let s = self.slots.get(slot)?;
        (!s.header.is_null() && s.generation == generation && magic.is_none_or(|m| m == s.magic)).then_some((slot, s.header))
    }

    fn remove(&mut self, slot: usize) -> (*mut Header, unsafe fn(*mut Header)) {
        let s = &mut self.slots[slot];
        let taken = (std::mem::replace(&mut s.header, std::ptr::null_mut()), s.drop_box);
        s.magic = 0;
        self.vacant.push(slot);
        taken
    }
}

/// Run a constructor: a handle, or NULL with the thread's error set.
pub(crate) fn create<P: Opaque>(func: &str, f: impl FnOnce() -> Result<P::Inner, Error>) -> *mut P {
    let result = catch_unwind(AssertUnwindSafe(|| {
        f().and_then(|inner| {
            let handle = Handle { header: Header { magic: P::MAGIC, poisoned: false, error: CString::default() }, inner };
            let value = table().insert::<P>(Box::new(handle)).ok_or_else(|| Error::new(IC_INTERNAL, "too many live handles"))?;
            Ok(value as *mut P)
        })
    }));
    let message = match result {
        Ok(Ok(ptr)) => return ptr,
        Ok(Err(e)) => format!("{func}: {}", e.message),
        Err(p) => format!("{func}: internal error (caught panic: {})", panic_message(p.as_ref())),
    };
    let _ = catch_unwind(AssertUnwindSafe(|| set_thread_error(&message)));
    std::ptr::null_mut()
}

/// The live handle behind `ptr` (checked: not NULL, right kind, not freed).
///
/// # Safety
///
/// No other thread uses the handle `ptr` names while the returned reference
/// lives (the C API's one-thread-per-handle rule). `ptr` itself may be any
/// value: it is only looked up in the table, never dereferenced.
pub(crate) unsafe fn handle_mut<'a, P: Opaque>(ptr: *mut P, func: &str) -> Result<&'a mut Handle<P::Inner>, Error> {
    if ptr.is_null() {
        return Err(Error::null(P::NAME));
    }
    let Some((_, header)) = table().find(ptr as usize, Some(P::MAGIC)) else {
        return Err(Error::invalid(P::NAME, format!("not a live {} handle (freed, or another kind)", P::NAME)));
    };
    // SAFETY: the slot is live and of kind P, so it holds a live
    // Box<Handle<P::Inner>> (`Opaque`'s contract); by this function's contract
    // no other thread holds a reference into it, and this thread's callers
    // (`run`) take one at a time.
    let h = unsafe { &mut *(header as *mut Handle<P::Inner>) };
    if h.header.poisoned {
        return Err(Error::new(IC_INTERNAL, format!("the handle is unusable after an internal error; free it (called {func})")));
    }
    Ok(h)
}

/// Run a method: its value, or the status, with the error recorded on the
/// handle (when it is one) and on the thread.
///
/// # Safety
///
/// As [`handle_mut`]: no other thread uses the handle `ptr` names during
/// the call; `ptr` may be any value.
pub(crate) unsafe fn run<P: Opaque, R>(ptr: *mut P, func: &str, f: impl FnOnce(&mut P::Inner) -> Result<R, Error>) -> Result<R, ic_status> {
    let result = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: this function's contract is `handle_mut`'s; `h` is the only
        // reference to the handle until `f` returns.
        let h = unsafe { handle_mut::<P>(ptr, func) }?;
        f(&mut h.inner)
    }));
    let (status, message, poison) = match result {
        Ok(Ok(value)) => return Ok(value),
        Ok(Err(e)) => (e.status, format!("{func}: {}", e.message), false),
        Err(p) => (
            IC_INTERNAL,
            format!("{func}: internal error (caught panic: {}); the handle is unusable, free it", panic_message(p.as_ref())),
            true,
        ),
    };
    let _ = catch_unwind(AssertUnwindSafe(|| {
        set_thread_error(&message);
        if let Some((_, header)) = table().find(ptr as usize, Some(P::MAGIC)) {
            // SAFETY: a live slot's header (the lock is held); the method's
            // borrow ended with `f`, whose result cannot borrow from it (`R`
            // does not name the argument's lifetime), and no other thread uses
            // the handle (this function's contract).
            let h = unsafe { &mut *header };
            h.error = c_string(&message);
            h.poisoned |= poison;
        }
    }));
    Err(status)
}

/// [`run`] for a method that returns only a status.
///
/// # Safety
///
/// As [`run`].
pub(crate) unsafe fn call<P: Opaque>(ptr: *mut P, func: &str, f: impl FnOnce(&mut P::Inner) -> Result<(), Error>) -> ic_status {
    // SAFETY: this function's contract is `run`'s.
    match unsafe { run(ptr, func, f) } {
        Ok(()) => IC_OK,
        Err(status) => status,
    }
}

/// A function without a handle: errors go to the thread.
pub(crate) fn call_free(func: &str, f: impl FnOnce() -> Result<(), Error>) -> ic_status {
    let (status, message) = match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(())) => return IC_OK,
        Ok(Err(e)) => (e.status, format!("{func}: {}", e.message)),
        Err(p) => (IC_INTERNAL, format!("{func}: internal error (caught panic: {})", panic_message(p.as_ref()))),
    };
    let _ = catch_unwind(AssertUnwindSafe(|| set_thread_error(&message)));
    status
}

/// Free the handle `ptr` names; NULL, a freed handle or another kind is
/// not touched (the latter two set the thread's error).
///
/// # Safety
///
/// No other thread uses the handle during the call (afterwards its value is
/// refused as any stale one is).
pub(crate) unsafe fn free<P: Opaque>(ptr: *mut P, func: &str) {
    if ptr.is_null() {
        return;
    }
    let _ = catch_unwind(AssertUnwindSafe(|| {
        let taken = {
            let mut t = table();
            t.find(ptr as usize, Some(P::MAGIC)).map(|(slot, _)| t.remove(slot))
        };
        match taken {
            // SAFETY: the slot held this box with its own drop function
            // (`insert` sets both) and, removed under the lock, no longer does,
            // so no later lookup reaches it; no other thread is inside a call
            // on it (this function's contract).
            Some((header, drop_box)) => unsafe { drop_box(header) },
            None => set_thread_error(&format!("{func}: not a live {} handle (freed twice, or another kind); nothing freed", P::NAME)),
        }
    }));
}

#[cfg(test)]
mod tests {
    use std::ffi::{c_void, CStr};

    use super::*;
    use crate::{ic_last_error, ic_sim, ic_sim_free, ic_sim_new, ic_sim_reset, SimState};

    #[test]
    fn a_panic_is_caught_reported_and_poisons_the_handle() {
        // SAFETY: no parameters, so no arrays to read.
        let sim = unsafe { ic_sim_new(1e-3, std::ptr::null(), std::ptr::null(), 0) };
        assert!(!sim.is_null());
        // SAFETY: this thread is the handle's only user.
        let status = unsafe { call(sim, "test_panic", |_| -> Result<(), Error> { panic!("deliberate") }) };
        assert_eq!(status, IC_INTERNAL);
        // SAFETY: this thread is the handle's only user; ic_last_error returns
        // a NUL-terminated string, never NULL, valid until the handle's next
        // failure.
        let msg = unsafe { CStr::from_ptr(ic_last_error(sim as *const c_void)) }.to_str().unwrap().to_string();
        assert!(msg.contains("deliberate") && msg.contains("unusable"), "{msg}");
        let x = [0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        // SAFETY: `x` has the nx = 8 entries of cube2d (not even read: the
        // handle is refused first); this thread is its only user.
        assert_eq!(unsafe { ic_sim_reset(sim, x.as_ptr()) }, IC_INTERNAL);
        // SAFETY: as above.
        unsafe { ic_sim_free(sim) };
        // A panicking constructor gives NULL and the thread's message.
        let p = create::<ic_sim>("test_new", || -> Result<SimState, Error> { panic!("in new") });
        assert!(p.is_null());
        // SAFETY: the thread's message: NUL-terminated, never NULL.
        let msg = unsafe { CStr::from_ptr(ic_last_error(std::ptr::null())) }.to_str().unwrap().to_string();
        assert!(msg.contains("in new"), "{msg}");
    }
}
