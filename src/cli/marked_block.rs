//! The generated blocks of Markdown pages (`policies-table`, `task-keys`): text between two
//! marker comments, found, replaced, and written or only checked.

use std::path::Path;

use anyhow::bail;

/// The byte range strictly between the `begin` and `end` markers of `text`; an error names the
/// file when a marker is missing or they are out of order.
pub fn block_range(
    text: &str,
    begin: &str,
    end: &str,
    path: &Path,
) -> anyhow::Result<std::ops::Range<usize>> {
    let (Some(start), Some(stop)) = (text.find(begin), text.find(end)) else {
        bail!("{} has no `{begin}` … `{end}` block", path.display());
    };
    if stop < start + begin.len() {
        bail!(
            "{}: the `{begin}` and `{end}` markers are out of order",
            path.display()
        );
    }
    Ok(start + begin.len()..stop)
}

/// `text` with the block between the markers replaced by `content`.
pub fn with_block(
    text: &str,
    begin: &str,
    end: &str,
    content: &str,
    path: &Path,
) -> anyhow::Result<String> {
    let range = block_range(text, begin, end, path)?;
    Ok(format!(
        "{}{content}{}",
        &text[..range.start],
        &text[range.end..]
    ))
}
