//! A series kept in bounded memory for the figures: every value while it
//! fits, then every second, fourth, ... (the resolution halves each time
//! it fills), plus the last value. The one thinning of a run of any
//! length: the plant's and offline runs' figures and windows, and the
//! report's figures.

/// At most `cap` values of a series of any length, evenly spaced in
/// their index, the first and the last included.
#[derive(Debug, Clone)]
pub struct Decimated<T> {
    cap: usize,
    kept: Vec<T>,
    /// One value in `stride` is kept (a power of two).
    stride: u64,
    count: u64,
    last: Option<T>,
}

impl<T: Clone + Default> Decimated<T> {
    /// [`Self::new`] with its memory allocated and written now, so that a
    /// process's memory in a run's first second is that of its last.
    pub fn prefaulted(cap: usize) -> Self {
        let mut d = Self::new(cap);
        d.kept = vec![T::default(); d.cap];
        d.kept.clear();
        d
    }
}

impl<T: Clone> Decimated<T> {
    /// An empty series keeping at most `cap` (at least 2) values.
    pub fn new(cap: usize) -> Self {
        let cap = cap.max(2);
        Self {
            cap,
            kept: Vec::new(),
            stride: 1,
            count: 0,
            last: None,
        }
    }

    /// The stride between the values kept (1: all of them so far).
    pub fn stride(&self) -> u64 {
        self.stride
    }

    /// Adds the next value.
    pub fn push(&mut self, v: T) {
        if self.count.is_multiple_of(self.stride) {
            if self.kept.len() == self.cap {
                // Full: keep every other one, at half the resolution.
                let mut i = 0;
                self.kept.retain(|_| {
                    i += 1;
                    i % 2 == 1
                });
                self.stride *= 2;
            }
            if self.count.is_multiple_of(self.stride) {
                self.kept.push(v.clone());
            }
        }
        self.last = Some(v);
        self.count += 1;
    }

    /// Forgets every value.
    pub fn clear(&mut self) {
        *self = Self::new(self.cap);
    }

    /// The values kept, in order, ending with the last one pushed: all of
    /// them if there were at most `cap`.
    pub fn into_values(self) -> Vec<T> {
        let mut v = self.kept;
        if let Some(last) = self.last
            && !(self.count - 1).is_multiple_of(self.stride)
        {
            v.push(last);
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_series_is_kept_whole() {
        let mut d = Decimated::new(100);
        (0..100).for_each(|i| d.push(i));
        assert_eq!(d.into_values(), (0..100).collect::<Vec<_>>());
    }

    #[test]
    fn a_long_series_is_thinned_evenly_and_never_holds_more_than_its_cap() {
        let mut d = Decimated::new(100);
        for i in 0..1_000_003u64 {
            d.push(i);
            assert!(d.kept.len() <= 100);
        }
        assert_eq!(d.count, 1_000_003);
        let v = d.into_values();
        assert!(v.len() > 50 && v.len() <= 101, "{}", v.len());
        assert_eq!(v[0], 0);
        assert_eq!(*v.last().unwrap(), 1_000_002, "the last value");
        let step = v[1] - v[0];
        assert!(step.is_power_of_two());
        assert!(v[..v.len() - 1].windows(2).all(|w| w[1] - w[0] == step));
    }
}
