//! Where the plant's loop hands each period's record: the loop keeps none
//! of them, so its memory does not grow with the run's length.

use flexloop_msgs::PeriodRecord;

/// Takes each period's record from the plant's loop once it is complete
/// (after it was published for the recorder).
///
/// Called inside the real-time loop: an implementation must not allocate,
/// lock, log or block, except in lockstep, where no deadline runs and it
/// may wait for room so that nothing is lost (the application's ring to
/// its writer thread does).
pub trait RecordSink {
    /// Period `r.seq`'s record.
    fn take(&mut self, r: &PeriodRecord);
}

/// Keeps records up to the capacity reserved before the loop, and drops
/// the rest: it never allocates. For tests and short runs.
impl RecordSink for Vec<PeriodRecord> {
    fn take(&mut self, r: &PeriodRecord) {
        if self.len() < self.capacity() {
            self.push(*r);
        }
    }
}

/// Keeps nothing (the recorder's copy is the run's record).
#[derive(Debug, Clone, Copy, Default)]
pub struct Discard;

impl RecordSink for Discard {
    fn take(&mut self, _: &PeriodRecord) {}
}

/// The sink a closure is (tests; an offline consumer).
impl<F: FnMut(&PeriodRecord)> RecordSink for F {
    fn take(&mut self, r: &PeriodRecord) {
        self(r)
    }
}
