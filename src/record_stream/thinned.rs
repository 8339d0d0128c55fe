//! A bounded, evenly spaced series of a run of any length.

/// At most `cap` values, evenly spread over what came so far: when full,
/// every other one is dropped and the stride doubles. Its memory is
/// allocated and written once, at creation.
pub struct Thinned<T: Copy + Default> {
    kept: Vec<T>,
    cap: usize,
    stride: u64,
    seen: u64,
}

impl<T: Copy + Default> Thinned<T> {
    /// Room for `cap` values (at least 2), written once now: the memory of
    /// a run's first second is that of its last.
    pub fn new(cap: usize) -> Self {
        let cap = cap.max(2);
        let mut kept = vec![T::default(); cap];
        kept.clear();
        Self {
            kept,
            cap,
            stride: 1,
            seen: 0,
        }
    }

    /// Takes the next value.
    pub fn add(&mut self, v: &T) {
        if self.seen.is_multiple_of(self.stride) {
            if self.kept.len() == self.cap {
                let mut i = 0;
                self.kept.retain(|_| {
                    i += 1;
                    i % 2 == 1
                });
                self.stride *= 2;
            }
            if self.seen.is_multiple_of(self.stride) {
                self.kept.push(*v);
            }
        }
        self.seen += 1;
    }

    /// The values kept, and the stride between them (1: all).
    pub fn into_parts(self) -> (Vec<T>, u64) {
        (self.kept, self.stride)
    }
}
