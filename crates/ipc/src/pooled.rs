//! [`PooledIpc`]: iceoryx2's `ipc::Service` with one change, so that a
//! publish allocates nothing in steady state.
//!
//! In iceoryx2 0.10.0 every loan (`loan_uninit`, and `loan` and
//! `send_copy`, which call it) creates the sample's shared state through
//! the service's `ArcThreadSafetyPolicy::new`; for `ipc::Service` that is
//! `SingleThreaded`, an `Rc::new`: one heap allocation per sample
//! (`port/details/chunk_mut_shared_state.rs:102`; upstream issue #101 is
//! about the same `Rc`s). [`Pooled`] is the same single-threaded
//! reference count, but a freed block goes onto a thread-local free list
//! for its size and `new` takes it back from there: after the first loan
//! no sample allocates. Every other associated type is copied verbatim
//! from `iceoryx2-0.10.0/src/service/ipc.rs`, so the shared-memory
//! resources are those of `ipc::Service` and the two interoperate.
//!
//! This leans on `iceoryx2::service::internal`, public but hidden from the
//! docs: iceoryx2 is pinned to `=0.10.0` for it. Re-check this file (the
//! list of associated types, and whether loans still allocate) on any
//! upgrade; `tests/it/no_alloc.rs` fails if a publish allocates again.

#![allow(unsafe_code)]

use core::cell::Cell;
use core::fmt::Debug;
use core::marker::PhantomData;
use core::ops::Deref;
use core::ptr::NonNull;
use std::alloc::Layout;

use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use iceoryx2_cal::arc_sync_policy::{ArcSyncPolicy, ArcSyncPolicyCreationError, LockGuard};
use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
use iceoryx2_cal::{
    bag, dynamic_storage, event, hash, monitoring, reactor, resizable_shared_memory, serialize,
    shared_memory, static_storage, zero_copy_connection,
};

/// Size classes of the free list (iceoryx2 uses two or three).
const CLASSES: usize = 16;

/// Free blocks of one layout, linked through their first word.
struct Class {
    size: Cell<usize>,
    align: Cell<usize>,
    head: Cell<*mut u8>,
}

#[allow(clippy::declare_interior_mutable_const)]
const EMPTY: Class = Class {
    size: Cell::new(0),
    align: Cell::new(0),
    head: Cell::new(core::ptr::null_mut()),
};

thread_local! {
    // Const-initialised and without Drop: using it never allocates and it
    // is valid for the whole life of the thread. Blocks left in it when
    // the thread ends are not freed (a few dozen bytes per class).
    static POOL: [Class; CLASSES] = const { [EMPTY; CLASSES] };
}

/// A block for `layout`: a recycled one, or a new one from the heap.
fn pool_take(layout: Layout) -> *mut u8 {
    POOL.with(|pool| {
        for c in pool {
            if c.size.get() == layout.size() && c.align.get() == layout.align() {
                let head = c.head.get();
                if !head.is_null() {
                    // SAFETY: `head` is a free block of this class; its
                    // first word holds the next free block (pool_give).
                    c.head.set(unsafe { *(head as *mut *mut u8) });
                    return head;
                }
                break;
            }
        }
        // SAFETY: `layout` has non-zero size (Inner holds a usize).
        unsafe { std::alloc::alloc(layout) }
    })
}

/// Returns a block of `layout` to its class (classes are claimed in
/// order, so a matching one always comes before the first empty one).
fn pool_give(layout: Layout, ptr: *mut u8) {
    POOL.with(|pool| {
        for c in pool {
            if c.size.get() == 0 {
                c.size.set(layout.size());
                c.align.set(layout.align());
            }
            if c.size.get() == layout.size() && c.align.get() == layout.align() {
                // SAFETY: the block is free, at least one word long and
                // word-aligned (Inner holds a usize).
                unsafe { *(ptr as *mut *mut u8) = c.head.get() };
                c.head.set(ptr);
                return;
            }
        }
        // SAFETY: `ptr` came from std::alloc::alloc with `layout`.
        unsafe { std::alloc::dealloc(ptr, layout) }
    })
}

/// The reference count and the value, in one block.
struct Inner<T> {
    refs: Cell<usize>,
    value: T,
}

/// A single-threaded reference-counted value whose memory is recycled
/// per thread: iceoryx2's `SingleThreaded` policy without the allocation.
/// Not `Send`, like `SingleThreaded` (an `Rc`).
pub struct Pooled<T: Send + Debug + Abandonable> {
    ptr: NonNull<Inner<T>>,
    _not_send: PhantomData<*const ()>,
}

impl<T: Send + Debug + Abandonable> Pooled<T> {
    fn inner(&self) -> &Inner<T> {
        // SAFETY: the block lives while any Pooled points to it.
        unsafe { self.ptr.as_ref() }
    }
}

impl<T: Send + Debug + Abandonable> Debug for Pooled<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Pooled")
            .field("value", &self.inner().value)
            .finish()
    }
}

impl<T: Send + Debug + Abandonable> Clone for Pooled<T> {
    fn clone(&self) -> Self {
        let r = &self.inner().refs;
        r.set(r.get() + 1);
        Self {
            ptr: self.ptr,
            _not_send: PhantomData,
        }
    }
}

impl<T: Send + Debug + Abandonable> Drop for Pooled<T> {
    fn drop(&mut self) {
        let r = &self.inner().refs;
        let n = r.get() - 1;
        r.set(n);
        if n == 0 {
            // SAFETY: this was the last reference: drop the value once and
            // recycle the block, which nothing else points to.
            unsafe {
                core::ptr::drop_in_place(&mut (*self.ptr.as_ptr()).value);
                pool_give(Layout::new::<Inner<T>>(), self.ptr.as_ptr().cast());
            }
        }
    }
}

impl<T: Send + Debug + Abandonable> Abandonable for Pooled<T> {
    // As SingleThreaded: the last owner abandons the value in place (and
    // the block leaks); otherwise only the count drops.
    unsafe fn abandon_in_place(this: NonNull<Self>) {
        // SAFETY: the caller passes a valid, live Pooled.
        let this = unsafe { this.as_ref() };
        let r = &this.inner().refs;
        if r.get() == 1 {
            // SAFETY: the only reference: nobody else sees the value.
            unsafe { T::abandon_in_place(NonNull::from_mut(&mut (*this.ptr.as_ptr()).value)) };
        } else {
            r.set(r.get() - 1);
        }
    }
}

/// `lock` of a single-threaded policy: a plain shared reference.
pub struct Guard<'a, T> {
    value: &'a T,
}

impl<T> Deref for Guard<'_, T> {
    type Target = T;
    fn deref(&self) -> &T {
        self.value
    }
}

impl<'a, T: Send + Debug + Abandonable> LockGuard<'a, T> for Guard<'a, T> {}

impl<T: Send + Debug + Abandonable> ArcSyncPolicy<T> for Pooled<T> {
    type LockGuard<'parent>
        = Guard<'parent, T>
    where
        Self: 'parent,
        T: 'parent;

    fn new(value: T) -> Result<Self, ArcSyncPolicyCreationError> {
        let layout = Layout::new::<Inner<T>>();
        let p = pool_take(layout) as *mut Inner<T>;
        let Some(ptr) = NonNull::new(p) else {
            return Err(ArcSyncPolicyCreationError::InsufficientResources);
        };
        // SAFETY: a fresh or recycled block of Inner<T>'s layout.
        unsafe {
            ptr.as_ptr().write(Inner {
                refs: Cell::new(1),
                value,
            })
        };
        Ok(Self {
            ptr,
            _not_send: PhantomData,
        })
    }

    fn lock(&self) -> Self::LockGuard<'_> {
        Guard {
            value: &self.inner().value,
        }
    }
}

/// `ipc::Service` with [`Pooled`] as its thread-safety policy.
#[derive(Debug, Clone)]
pub struct PooledIpc {}

/// iceoryx2's `ipc::Service` with an allocation-free sample policy: the
/// service type of every port of this crate.
pub(crate) type Svc = PooledIpc;

impl iceoryx2::service::Service for PooledIpc {
    type StaticStorage = static_storage::recommended::Ipc;
    type ConfigSerializer = serialize::recommended::Recommended;
    type PersistentDynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::recommended::PersistentIpc<T>;
    type Bag = bag::recommended::Recommended;
    type DynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<T>;
    type ServiceNameHasher = hash::recommended::Recommended;
    type SharedMemory = shared_memory::recommended::Ipc<PoolAllocator>;
    type ResizableSharedMemory = resizable_shared_memory::recommended::Ipc<PoolAllocator>;
    type Connection = zero_copy_connection::recommended::Ipc;
    type Event = event::recommended::Ipc;
    type Monitoring = monitoring::recommended::Ipc;
    type Reactor = reactor::recommended::Ipc;
    // The one change from ipc::Service (there: SingleThreaded<T>).
    type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> = Pooled<T>;
    type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
        dynamic_storage::recommended::Ipc<KeyType>;
    type BlackboardPayload = shared_memory::recommended::Ipc<BumpAllocator>;
    type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
}

impl iceoryx2::service::internal::ServiceInternal<PooledIpc> for PooledIpc {}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug)]
    struct Counted<'a>(&'a Cell<u32>);
    impl Drop for Counted<'_> {
        fn drop(&mut self) {
            self.0.set(self.0.get() + 1);
        }
    }
    // SAFETY-free: the test value has nothing to abandon.
    impl Abandonable for Counted<'_> {
        unsafe fn abandon_in_place(_: NonNull<Self>) {}
    }
    // The policy requires Send values; the test uses one thread only.
    #[allow(unsafe_code)]
    unsafe impl Send for Counted<'_> {}

    #[test]
    fn the_value_drops_once_after_the_last_clone_and_its_block_is_reused() {
        let drops = Cell::new(0);
        let a = Pooled::new(Counted(&drops)).unwrap();
        let first = a.ptr.as_ptr() as usize;
        let b = a.clone();
        drop(a);
        assert_eq!(drops.get(), 0);
        assert_eq!(b.lock().0.get(), 0);
        drop(b);
        assert_eq!(drops.get(), 1);
        let c = Pooled::new(Counted(&drops)).unwrap();
        assert_eq!(
            c.ptr.as_ptr() as usize,
            first,
            "the freed block is taken back"
        );
    }
}
