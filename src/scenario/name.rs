//! A scenario's name, checked before it becomes part of a path.

use anyhow::{Result, bail};

/// The longest scenario name, characters.
pub const NAME_LIMIT: usize = 64;

/// A scenario's name becomes a directory name (`flexloop sim`'s default
/// `results/<name>`) and a file name's part: 1 to [`NAME_LIMIT`] ASCII
/// letters, digits, `-`, `_` and `.`, not starting with `.`, so that it
/// can name nothing but one entry of the directory it is put in.
pub fn check_name(name: &str) -> Result<()> {
    if name.is_empty() || name.len() > NAME_LIMIT {
        bail!(
            "must be 1 to {NAME_LIMIT} characters, got {}",
            name.chars().count()
        );
    }
    if name.starts_with('.') {
        bail!("must not start with `.`, got {name:?}");
    }
    if let Some(c) = name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.')))
    {
        bail!("may hold letters, digits, `-`, `_` and `.`, not {c:?} (in {name:?})");
    }
    Ok(())
}
