//! Line reading shared by the text readers.

use crate::error::{Error, Result};
use std::io::BufRead;

/// The non-blank lines of `r` with their 1-based line numbers, trimmed and with a
/// leading byte-order mark removed; a read error names its line.
///
/// ```
/// let v: Vec<_> = cempack::io::text::nonblank_lines("a\n\n b \n".as_bytes()).collect::<Result<_, _>>().unwrap();
/// assert_eq!(v, vec![(1, "a".to_string()), (3, "b".to_string())]);
/// ```
pub fn nonblank_lines<R: BufRead>(r: R) -> impl Iterator<Item = Result<(usize, String)>> {
    r.lines().enumerate().filter_map(|(i, line)| {
        let n = i + 1;
        match line {
            Err(e) => Some(Err(Error::parse(n, "line", format!("cannot read: {e}")))),
            Ok(l) => {
                let t = l.trim().trim_start_matches('\u{feff}').trim();
                (!t.is_empty()).then(|| Ok((n, t.to_string())))
            }
        }
    })
}
