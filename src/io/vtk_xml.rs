//! The appended-data part shared by the VTK XML writers ([`super::vti`], [`super::vtp`]).
//! Specification: `formats/vti.md` (section "Appended data").
//!
//! Every array is stored after `<AppendedData encoding="raw">` and one `_`, at the byte
//! offset named by its `DataArray`'s `offset` attribute (counted from the byte after the
//! `_`). With `header_type="UInt64"`:
//!
//! - uncompressed: one little-endian `u64` byte count, then the bytes;
//! - zlib (`compressor="vtkZLibDataCompressor"`): the header
//!   `[nblocks, block_size, last_block_size, csize_1 .. csize_nblocks]` (all `u64` LE;
//!   `last_block_size` is 0 when the last block is full), then each block compressed on
//!   its own as a zlib stream.
//!
//! The writer streams: it reserves the header and the `offset` attributes (as spaces),
//! writes the blocks as they come, then seeks back to fill them in (the way VTK's own
//! writer does), so it needs `Write + Seek` but never holds more than one block.

use crate::error::{Error, Result};
use flate2::write::ZlibEncoder;
use flate2::Compression;
use std::io::{Seek, SeekFrom, Write};

/// How the VTK XML writers encode their appended data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct XmlOptions {
    /// zlib-compress each block (default true).
    pub compress: bool,
    /// Uncompressed bytes per block (default 1 MiB).
    pub block_size: usize,
    /// zlib level 0..=9 (default 6).
    pub level: u32,
}

impl Default for XmlOptions {
    fn default() -> Self {
        XmlOptions {
            compress: true,
            block_size: 1 << 20,
            level: 6,
        }
    }
}

/// The marker a `DataArray` tag carries where its `offset` attribute goes; see
/// [`data_array`].
const OFFSET_MARK: &str = "\u{1}OFFSET\u{1}";
/// Bytes reserved for ` offset="N"` (N up to 20 digits).
const SLOT: usize = 32;

/// The text of the `<VTKFile ...>` start tag.
pub(crate) fn vtk_file_tag(kind: &str, opts: &XmlOptions) -> String {
    format!(
        "<VTKFile type=\"{kind}\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\"{}>\n",
        if opts.compress {
            " compressor=\"vtkZLibDataCompressor\""
        } else {
            ""
        }
    )
}

/// A `<DataArray .../>` line with an appended-data offset to be filled in.
pub(crate) fn data_array(indent: usize, vtk_type: &str, name: &str, components: usize) -> String {
    let comps = if components > 1 {
        format!(" NumberOfComponents=\"{components}\"")
    } else {
        String::new()
    };
    format!(
        "{:indent$}<DataArray type=\"{vtk_type}\" Name=\"{name}\"{comps} format=\"appended\"{OFFSET_MARK}/>\n",
        ""
    )
}

/// Writer of the appended data section.
pub(crate) struct Appended<'w, W: Write + Seek> {
    w: &'w mut W,
    pos: u64,
    opts: XmlOptions,
    slots: Vec<u64>,
    offsets: Vec<u64>,
    data_start: u64,
    array: Option<ArrayState>,
}

struct ArrayState {
    raw_len: u64,
    pushed: u64,
    header_pos: u64,
    /// The block being filled.
    block: Vec<u8>,
    /// Full blocks waiting to be compressed together (in parallel).
    pending: Vec<Vec<u8>>,
    csizes: Vec<u64>,
}

/// Full blocks compressed in one parallel batch: bounded, so memory stays a few blocks.
fn batch_len() -> usize {
    (2 * rayon::current_num_threads()).clamp(2, 16)
}

impl<'w, W: Write + Seek> Appended<'w, W> {
    /// Write `head` (the XML up to the closing of the last data element, holding one
    /// offset marker per array) and open the appended section. `w` must be at the
    /// start of the file.
    pub(crate) fn start(w: &'w mut W, head: &str, opts: XmlOptions) -> Result<Self> {
        let mut me = Appended {
            w,
            pos: 0,
            opts,
            slots: Vec::new(),
            offsets: Vec::new(),
            data_start: 0,
            array: None,
        };
        let mut rest = head;
        while let Some(i) = rest.find(OFFSET_MARK) {
            me.put(&rest.as_bytes()[..i])?;
            me.slots.push(me.pos);
            me.put(&[b' '; SLOT])?;
            rest = &rest[i + OFFSET_MARK.len()..];
        }
        me.put(rest.as_bytes())?;
        me.put(b"  <AppendedData encoding=\"raw\">\n   _")?;
        me.data_start = me.pos;
        Ok(me)
    }

    fn put(&mut self, b: &[u8]) -> Result<()> {
        self.w.write_all(b)?;
        self.pos += b.len() as u64;
        Ok(())
    }

    /// Begin the next array, of `raw_len` uncompressed bytes.
    pub(crate) fn begin_array(&mut self, raw_len: u64) -> Result<()> {
        assert!(self.array.is_none(), "previous array not ended");
        self.offsets.push(self.pos - self.data_start);
        let bs = self.opts.block_size.max(1) as u64;
        let header_pos = self.pos;
        if self.opts.compress {
            let nblocks = raw_len.div_ceil(bs);
            let zeros = vec![0u8; 8 * (3 + nblocks as usize)];
            self.put(&zeros)?;
        } else {
            self.put(&raw_len.to_le_bytes())?;
        }
        self.array = Some(ArrayState {
            raw_len,
            pushed: 0,
            header_pos,
            block: Vec::with_capacity(if self.opts.compress { bs as usize } else { 0 }),
            pending: Vec::new(),
            csizes: Vec::new(),
        });
        Ok(())
    }

    /// Append bytes of the current array.
    pub(crate) fn push(&mut self, mut bytes: &[u8]) -> Result<()> {
        let mut a = self.array.take().expect("push outside an array");
        a.pushed += bytes.len() as u64;
        if !self.opts.compress {
            self.put(bytes)?;
        } else {
            let bs = self.opts.block_size.max(1);
            while !bytes.is_empty() {
                let take = (bs - a.block.len()).min(bytes.len());
                a.block.extend_from_slice(&bytes[..take]);
                bytes = &bytes[take..];
                if a.block.len() == bs {
                    let full = std::mem::replace(&mut a.block, Vec::with_capacity(bs));
                    a.pending.push(full);
                    if a.pending.len() >= batch_len() {
                        self.compress_pending(&mut a)?;
                    }
                }
            }
        }
        self.array = Some(a);
        Ok(())
    }

    /// Compress the pending blocks, each as its own zlib stream, in parallel; write
    /// them in order. The bytes do not depend on the thread count.
    fn compress_pending(&mut self, a: &mut ArrayState) -> Result<()> {
        use rayon::prelude::*;
        let level = Compression::new(self.opts.level);
        let out: Vec<std::io::Result<Vec<u8>>> = a
            .pending
            .par_iter()
            .map(|b| {
                let mut enc = ZlibEncoder::new(Vec::with_capacity(b.len() / 4), level);
                enc.write_all(b)?;
                enc.finish()
            })
            .collect();
        a.pending.clear();
        for c in out {
            let c = c?;
            self.put(&c)?;
            a.csizes.push(c.len() as u64);
        }
        Ok(())
    }

    /// End the current array (checks that exactly `raw_len` bytes came).
    pub(crate) fn end_array(&mut self) -> Result<()> {
        let mut a = self.array.take().expect("end outside an array");
        if a.pushed != a.raw_len {
            return Err(Error::invalid(
                "vtk array",
                format!("announced {} bytes but wrote {}", a.raw_len, a.pushed),
            ));
        }
        if self.opts.compress {
            if !a.block.is_empty() {
                let last = std::mem::take(&mut a.block);
                a.pending.push(last);
            }
            self.compress_pending(&mut a)?;
            let bs = self.opts.block_size.max(1) as u64;
            let mut header = Vec::with_capacity(8 * (3 + a.csizes.len()));
            header.extend_from_slice(&(a.csizes.len() as u64).to_le_bytes());
            header.extend_from_slice(&bs.to_le_bytes());
            header.extend_from_slice(&(a.raw_len % bs).to_le_bytes());
            for c in &a.csizes {
                header.extend_from_slice(&c.to_le_bytes());
            }
            self.w.seek(SeekFrom::Start(a.header_pos))?;
            self.w.write_all(&header)?;
            self.w.seek(SeekFrom::Start(self.pos))?;
        }
        Ok(())
    }

    /// Close the file and fill in the offsets.
    pub(crate) fn finish(mut self) -> Result<()> {
        assert!(self.array.is_none(), "array not ended");
        assert_eq!(
            self.slots.len(),
            self.offsets.len(),
            "offset slots vs arrays"
        );
        self.put(b"\n  </AppendedData>\n</VTKFile>\n")?;
        for (slot, off) in self.slots.iter().zip(&self.offsets) {
            let text = format!("{:<SLOT$}", format!(" offset=\"{off}\""));
            self.w.seek(SeekFrom::Start(*slot))?;
            self.w.write_all(text.as_bytes())?;
        }
        self.w.seek(SeekFrom::Start(self.pos))?;
        Ok(())
    }
}
