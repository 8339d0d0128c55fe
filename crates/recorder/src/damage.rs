//! What a reader says of a damaged file: where the damage was found, and
//! the file's text made safe to print.

use std::path::PathBuf;

/// Where reading a damaged file stopped: everything before was read.
///
/// ```
/// let d = flexloop_recorder::Damage {
///     file: "run.mcap".into(),
///     at_byte: 4096,
///     file_bytes: 10_000,
///     why: "bad chunk CRC".into(),
/// };
/// assert_eq!(d.to_string(), "run.mcap: damaged at byte 4096 of 10000 (bad chunk CRC)");
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Damage {
    /// The file (a piece, for a split recording).
    pub file: PathBuf,
    /// The bytes read when the damage was found: it lies in the record
    /// (or chunk) that ends here.
    pub at_byte: u64,
    /// The file's size.
    pub file_bytes: u64,
    /// What was wrong, [`printable`].
    pub why: String,
}

impl std::fmt::Display for Damage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}: damaged at byte {} of {} ({})",
            self.file.display(),
            self.at_byte,
            self.file_bytes,
            self.why
        )
    }
}

/// `text` (from a file: a topic, an event's kind, a configuration's
/// name) with every character a terminal would act on escaped (`\u{1b}`
/// for ESC, `\n` for a newline, the bidirectional overrides too), so
/// that printing it prints only what it says, on one line.
///
/// ```
/// assert_eq!(flexloop_recorder::printable("a\x1b[2Jb\n"), "a\\u{1b}[2Jb\\n");
/// assert_eq!(flexloop_recorder::printable("µs ok"), "µs ok");
/// ```
pub fn printable(text: &str) -> String {
    let acts = |c: char| {
        c.is_control()
            || matches!(c, '\u{200e}' | '\u{200f}' | '\u{202a}'..='\u{202e}' | '\u{2066}'..='\u{2069}')
    };
    if !text.chars().any(acts) {
        return text.to_owned();
    }
    text.chars()
        .map(|c| match acts(c) {
            true => c.escape_debug().to_string(),
            false => c.to_string(),
        })
        .collect()
}
