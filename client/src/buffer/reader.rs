//! Each thread's reader state: its handle on the epoch collector, and its path cache, in one
//! thread-local. A read looks it up once; `crossbeam_epoch::pin` would look up a thread-local
//! of its own besides.
//!
//! A read pins the thread for its duration only, so a thread that stops reading holds up no
//! reclamation: an idle reader holding its epoch would keep every ring writers retire
//! meanwhile (docs/performance-notes.md).

use std::cell::RefCell;
use std::rc::Rc;

use crossbeam_epoch::{Guard, LocalHandle};

use super::paths::Paths;

struct Reader {
    handle: LocalHandle,
    paths: Paths,
}

thread_local! {
    /// Shared out by reference count, so that a read runs outside the thread-local's closure
    /// and its answer is returned straight, not through `try_with`'s layers.
    static READER: Rc<RefCell<Reader>> = Rc::new(RefCell::new(Reader {
        handle: crossbeam_epoch::default_collector().register(),
        paths: Paths::new(),
    }));
}

/// Runs `f` with this thread pinned and its path cache; or, should the thread's state be in
/// use or gone (a read from a thread-local destructor), pinned afresh with an empty cache.
#[inline(always)]
pub(crate) fn with<R>(f: impl FnOnce(&Guard, &mut Paths) -> R) -> R {
    if let Ok(reader) = READER.try_with(Rc::clone)
        && let Ok(mut reader) = reader.try_borrow_mut()
    {
        let reader = &mut *reader;
        let guard = reader.handle.pin();
        return f(&guard, &mut reader.paths);
    }
    without_reader(f)
}

/// [`with`] for a thread whose state is in use or gone. Out of line, so that its empty path
/// cache is not part of every read's stack frame.
#[cold]
#[inline(never)]
fn without_reader<R>(f: impl FnOnce(&Guard, &mut Paths) -> R) -> R {
    f(&crossbeam_epoch::pin(), &mut Paths::new())
}
