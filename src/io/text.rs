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

/// Refuse compressed and binary input with a message that says what it is: gzip, bzip2,
/// xz, zstd, zip and `.npy` by their magic numbers, and a NUL or control byte in the first
/// 64 KiB (with `ascii`, any byte above 0x7f too, as in image files; else the text must be
/// UTF-8). Errors are at line 0 (or the line of the byte), field `file`.
///
/// ```
/// use cempack::io::text::check_text;
/// assert!(check_text(b"1.0 0.5\n", true).is_ok());
/// assert!(check_text("size (\u{b5}m)\n".as_bytes(), false).is_ok());
/// let e = check_text(&[0x1f, 0x8b, 8, 0], false).unwrap_err();
/// assert!(e.to_string().contains("gzip-compressed"));
/// assert!(check_text(b"1\x002", false).unwrap_err().to_string().contains("binary"));
/// ```
pub fn check_text(bytes: &[u8], ascii: bool) -> Result<()> {
    if bytes.starts_with(&[0x1f, 0x8b]) {
        return Err(Error::parse(
            0,
            "file",
            "the file is gzip-compressed; decompress it first (gunzip FILE)",
        ));
    }
    for (magic, what) in [
        (&b"PK\x03\x04"[..], "a zip archive"),
        (&b"BZh"[..], "bzip2-compressed"),
        (&[0xfd, b'7', b'z', b'X', b'Z', 0][..], "xz-compressed"),
        (&[0x28, 0xb5, 0x2f, 0xfd][..], "zstd-compressed"),
        (&b"\x93NUMPY"[..], "a NumPy .npy file"),
    ] {
        if bytes.starts_with(magic) {
            return Err(Error::parse(
                0,
                "file",
                format!("the file is {what}, not a text file"),
            ));
        }
    }
    let head = &bytes[..bytes.len().min(1 << 16)];
    let bad = |b: u8| b == 0 || (b < 0x20 && !b.is_ascii_whitespace()) || (ascii && b >= 0x80);
    let at = head.iter().position(|&b| bad(b)).or_else(|| {
        if ascii {
            return None;
        }
        match std::str::from_utf8(head) {
            Ok(_) => None,
            // A character cut at the 64 KiB mark is not an error.
            Err(e) if e.error_len().is_none() => None,
            Err(e) => Some(e.valid_up_to()),
        }
    });
    if let Some(at) = at {
        let line = 1 + head[..at].iter().filter(|&&b| b == b'\n').count();
        return Err(Error::parse(
            line,
            "file",
            format!(
                "the file is binary, not text (byte 0x{:02x} at offset {at})",
                head[at]
            ),
        ));
    }
    Ok(())
}

/// A finite number in field `field` of line `line`: errors say whether `s` is no number
/// or not finite (the text readers' one rule).
///
/// ```
/// use cempack::io::text::finite_number;
/// assert_eq!(finite_number(3, "r", "1.5").unwrap(), 1.5);
/// assert!(finite_number(3, "r", "inf").unwrap_err().to_string().contains("`inf` is not finite"));
/// assert!(finite_number(3, "r", "x").unwrap_err().to_string().contains("`x` is not a number"));
/// ```
pub fn finite_number(line: usize, field: &str, s: &str) -> Result<f64> {
    let v: f64 = s
        .parse()
        .map_err(|_| Error::parse(line, field, format!("`{s}` is not a number")))?;
    if !v.is_finite() {
        return Err(Error::parse(line, field, format!("`{s}` is not finite")));
    }
    Ok(v)
}
