//! The model is statically sized; this picks the instance for a run-time
//! element count.

/// Calls `$f::<NE, D, N>($args)` for the element count `$ne` (1, 2, 4 or 8,
/// checked by the argument parser).
macro_rules! with_elements {
    ($ne:expr, $f:ident ( $($arg:expr),* $(,)? )) => {
        match $ne {
            1 => $f::<1, 11, 8>($($arg),*),
            2 => $f::<2, 19, 16>($($arg),*),
            4 => $f::<4, 35, 32>($($arg),*),
            8 => $f::<8, 67, 64>($($arg),*),
            other => Err(anyhow::anyhow!("unsupported element count {other} (use 1, 2, 4 or 8)")),
        }
    };
}

pub(crate) use with_elements;
