//! Exports (`cempack::export`, `cempack convert`): header snapshots, payload hashes, and
//! independent readers per format: NumPy (python3) for .npy and raw+mhd, readers written
//! here from the public specifications for .vti/.vtp (VTK XML file formats), .vtk (VTK
//! legacy format) and TIFF (TIFF 6.0). None of them calls cempack's writer code.

use crate::common::{cempack, scratch, sha256, stderr};
use cempack::export::{self, ExportOptions, Format, SolidPhases, VoxelValues};
use cempack::io::vtk_xml::XmlOptions;
use cempack::{Lattice, Particle, ParticleImage, PhaseImage};
use std::collections::HashMap;
use std::io::Read;
use std::path::Path;
use std::process::Command;

// ---------------------------------------------------------------- test images

/// 5 x 4 x 3 at 0.5 um, every voxel different enough that a transposition shows.
fn tiny() -> PhaseImage {
    let lattice = Lattice::periodic([5, 4, 3], 0.5);
    let voxels = (0..lattice.len())
        .map(|i| match i % 9 {
            0 | 4 => 0,
            k => [1u8, 2, 3, 4, 7, 13, 33, 18][k - 1],
        })
        .collect();
    let mut img = PhaseImage { lattice, voxels };
    img.voxels[img.lattice.index(4, 3, 2)] = 200; // an id no table knows
    img
}

fn tiny_ids(img: &PhaseImage) -> ParticleImage {
    let mut p = ParticleImage::empty(img.lattice);
    for (i, id) in p.ids.iter_mut().enumerate() {
        *id = if img.voxels[i] == 0 {
            0
        } else {
            2 + (i as u32 * 37) % 11
        };
    }
    p.ids[img.lattice.index(1, 2, 0)] = 70_001; // needs more than 16 bits
    p
}

/// Voxel (x, y, z) of the source, through `Lattice::index`.
fn at(img: &PhaseImage, x: usize, y: usize, z: usize) -> u8 {
    img.voxels[img.lattice.index(x, y, z)]
}

fn write_img_file(dir: &Path, img: &PhaseImage) -> std::path::PathBuf {
    let p = dir.join("tiny.img");
    cempack::io::atomic::write_file(&p, |w| {
        cempack::io::vcctl::write_img(w, img, Default::default())
    })
    .unwrap();
    p
}

// ---------------------------------------------------------------- VTK XML reader
// Written from "VTK File Formats" (XML formats, appended data, compressed data layout).

struct XmlTag {
    name: String,
    attrs: HashMap<String, String>,
}

/// The tags of the XML part (everything before the appended data's `_`).
fn xml_tags(text: &str) -> Vec<XmlTag> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find('<') {
        let j = rest[i..].find('>').expect("unclosed tag") + i;
        let body = rest[i + 1..j].trim_end_matches('/').trim();
        rest = &rest[j + 1..];
        if body.starts_with('?') || body.starts_with('/') {
            continue;
        }
        let (name, mut a) = body.split_once(char::is_whitespace).unwrap_or((body, ""));
        let mut attrs = HashMap::new();
        loop {
            a = a.trim_start();
            let Some(eq) = a.find('=') else { break };
            let key = a[..eq].trim().to_string();
            let after = a[eq + 1..].trim_start();
            assert!(after.starts_with('"'), "attribute {key} not quoted");
            let end = after[1..].find('"').unwrap() + 1;
            attrs.insert(key, after[1..end].to_string());
            a = &after[end + 1..];
        }
        out.push(XmlTag {
            name: name.to_string(),
            attrs,
        });
    }
    out
}

struct VtkXml {
    tags: Vec<XmlTag>,
    /// Decoded arrays by Name, raw little-endian bytes.
    arrays: HashMap<String, (String, Vec<u8>)>,
}

fn u64_at(b: &[u8], i: usize) -> u64 {
    u64::from_le_bytes(b[i..i + 8].try_into().unwrap())
}

fn read_vtk_xml(bytes: &[u8]) -> VtkXml {
    let marker = b"<AppendedData encoding=\"raw\">";
    let m = bytes
        .windows(marker.len())
        .position(|w| w == marker)
        .expect("no raw AppendedData");
    let us = m + bytes[m..].iter().position(|&b| b == b'_').unwrap();
    let data = &bytes[us + 1..];
    let text = std::str::from_utf8(&bytes[..m]).unwrap();
    let tags = xml_tags(text);
    let file = tags.iter().find(|t| t.name == "VTKFile").unwrap();
    assert_eq!(file.attrs["byte_order"], "LittleEndian");
    assert_eq!(file.attrs["header_type"], "UInt64");
    let zlib = match file.attrs.get("compressor").map(String::as_str) {
        Some("vtkZLibDataCompressor") => true,
        None => false,
        Some(other) => panic!("unknown compressor {other}"),
    };
    let mut arrays = HashMap::new();
    for t in tags.iter().filter(|t| t.name == "DataArray") {
        assert_eq!(t.attrs["format"], "appended");
        let off: usize = t.attrs["offset"].trim().parse().unwrap();
        let raw = if zlib {
            let nb = u64_at(data, off) as usize;
            let bs = u64_at(data, off + 8) as usize;
            let last = u64_at(data, off + 16) as usize;
            let mut at = off + 24 + 8 * nb;
            let mut raw = Vec::new();
            for k in 0..nb {
                let cs = u64_at(data, off + 24 + 8 * k) as usize;
                let mut block = Vec::new();
                flate2::read::ZlibDecoder::new(&data[at..at + cs])
                    .read_to_end(&mut block)
                    .unwrap();
                let want = if k == nb - 1 && last != 0 { last } else { bs };
                assert_eq!(block.len(), want, "block {k} size");
                raw.extend(block);
                at += cs;
            }
            raw
        } else {
            let n = u64_at(data, off) as usize;
            data[off + 8..off + 8 + n].to_vec()
        };
        arrays.insert(t.attrs["Name"].clone(), (t.attrs["type"].clone(), raw));
    }
    VtkXml { tags, arrays }
}

fn tag<'a>(f: &'a VtkXml, name: &str) -> &'a XmlTag {
    f.tags.iter().find(|t| t.name == name).unwrap()
}

fn head_text(bytes: &[u8]) -> String {
    let m = bytes.windows(4).position(|w| w == b"   _").unwrap();
    String::from_utf8(bytes[..m + 4].to_vec()).unwrap()
}

/// Check a decoded .vti against the source: extent, spacing, and every voxel in VTK
/// order (x fastest).
fn check_vti(
    bytes: &[u8],
    img: &PhaseImage,
    name: &str,
    lut: &[u8; 256],
    ids: Option<&ParticleImage>,
) {
    let f = read_vtk_xml(bytes);
    let [nx, ny, nz] = img.lattice.dims;
    let im = tag(&f, "ImageData");
    assert_eq!(im.attrs["WholeExtent"], format!("0 {nx} 0 {ny} 0 {nz}"));
    let sp: Vec<f64> = im.attrs["Spacing"]
        .split(' ')
        .map(|s| s.parse().unwrap())
        .collect();
    assert_eq!(sp, vec![img.lattice.resolution_um; 3]);
    let (ty, phase) = &f.arrays[name];
    assert_eq!(ty, "UInt8");
    assert_eq!(phase.len(), nx * ny * nz);
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                let v = phase[x + nx * (y + ny * z)];
                assert_eq!(v, lut[at(img, x, y, z) as usize], "voxel {x} {y} {z}");
            }
        }
    }
    match ids {
        Some(p) => {
            let (ty, raw) = &f.arrays["particle"];
            assert_eq!(ty, "UInt32");
            for z in 0..nz {
                for y in 0..ny {
                    for x in 0..nx {
                        let k = 4 * (x + nx * (y + ny * z));
                        let v = u32::from_le_bytes(raw[k..k + 4].try_into().unwrap());
                        assert_eq!(v, p.ids[p.lattice.index(x, y, z)], "id at {x} {y} {z}");
                    }
                }
            }
        }
        None => assert!(!f.arrays.contains_key("particle")),
    }
}

fn vti_bytes(
    img: &PhaseImage,
    values: &VoxelValues,
    ids: Option<&ParticleImage>,
    opts: XmlOptions,
) -> Vec<u8> {
    let mut c = std::io::Cursor::new(Vec::new());
    cempack::io::vti::write(&mut c, img, values, ids, &opts).unwrap();
    c.into_inner()
}

#[test]
fn vti_compressed_roundtrip_with_particle_ids() {
    let img = tiny();
    let ids = tiny_ids(&img);
    let b = vti_bytes(&img, &VoxelValues::Phase, Some(&ids), XmlOptions::default());
    check_vti(&b, &img, "phase", &VoxelValues::Phase.lut(), Some(&ids));
    insta::assert_snapshot!("vti_head_compressed_ids", head_text(&b));
    insta::assert_snapshot!(
        "vti_payload_compressed_ids",
        format!("len={} sha256={}", b.len(), sha256(&b))
    );
}

#[test]
fn vti_uncompressed_roundtrip() {
    let img = tiny();
    let o = XmlOptions {
        compress: false,
        ..Default::default()
    };
    let b = vti_bytes(&img, &VoxelValues::Phase, None, o);
    check_vti(&b, &img, "phase", &VoxelValues::Phase.lut(), None);
    insta::assert_snapshot!("vti_head_raw", head_text(&b));
    insta::assert_snapshot!(
        "vti_payload_raw",
        format!("len={} sha256={}", b.len(), sha256(&b))
    );
}

#[test]
fn vti_many_blocks_partial_and_full_last_block() {
    let img = tiny(); // 60 voxels, 240 bytes of ids
    let ids = tiny_ids(&img);
    for bs in [7, 12, 60, 1000] {
        let o = XmlOptions {
            block_size: bs,
            ..Default::default()
        };
        let b = vti_bytes(&img, &VoxelValues::Phase, Some(&ids), o);
        check_vti(&b, &img, "phase", &VoxelValues::Phase.lut(), Some(&ids));
    }
}

#[test]
fn vti_mask_with_chosen_solid_phases() {
    let img = tiny();
    let solid = SolidPhases::parse("cement,gypsum").unwrap();
    let values = VoxelValues::Solid(solid.clone());
    let b = vti_bytes(&img, &values, None, XmlOptions::default());
    let mut lut = [0u8; 256];
    lut[1] = 1;
    lut[7] = 1;
    check_vti(&b, &img, "solid", &lut, None);
    assert!(head_text(&b).contains(r#"<CellData Scalars="solid">"#));
}

#[test]
fn vti_several_slabs_match_naive_order() {
    // plane of 1.1 M voxels: slabs of 3 z slices, so 5 slices take two slabs.
    let lattice = Lattice::periodic([1100, 1000, 5], 1.0);
    let voxels = (0..lattice.len()).map(|i| (i % 251) as u8).collect();
    let img = PhaseImage { lattice, voxels };
    let o = XmlOptions {
        compress: false,
        ..Default::default()
    };
    let b = vti_bytes(&img, &VoxelValues::Phase, None, o);
    let f = read_vtk_xml(&b);
    let phase = &f.arrays["phase"].1;
    let [nx, ny, nz] = lattice.dims;
    for z in 0..nz {
        for y in (0..ny).step_by(7) {
            for x in (0..nx).step_by(3) {
                assert_eq!(phase[x + nx * (y + ny * z)], at(&img, x, y, z));
            }
        }
    }
}

#[test]
fn vtp_points_radius_phase() {
    let ps = vec![
        Particle {
            id: 2,
            phase: 1,
            centre: [1.0, 2.0, 3.0],
            diameter: 5,
            voxels: 81,
        },
        Particle {
            id: 3,
            phase: 7,
            centre: [4.5, 0.5, 9.5],
            diameter: 4,
            voxels: 32,
        },
        Particle {
            id: 4,
            phase: 0,
            centre: [0.0, 0.0, 0.0],
            diameter: 1,
            voxels: 1,
        },
    ];
    let values = VoxelValues::Solid(SolidPhases::default());
    for compress in [true, false] {
        let mut c = std::io::Cursor::new(Vec::new());
        let o = XmlOptions {
            compress,
            ..Default::default()
        };
        cempack::io::vtp::write(&mut c, &ps, 0.5, &values, &o).unwrap();
        let b = c.into_inner();
        let f = read_vtk_xml(&b);
        let piece = tag(&f, "Piece");
        assert_eq!(piece.attrs["NumberOfPoints"], "3");
        assert_eq!(piece.attrs["NumberOfVerts"], "3");
        let f64s = |name: &str| -> Vec<f64> {
            let (ty, raw) = &f.arrays[name];
            assert_eq!(ty, "Float64");
            raw.chunks(8)
                .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
                .collect()
        };
        assert_eq!(
            f64s("Points"),
            vec![0.75, 1.25, 1.75, 2.5, 0.5, 5.0, 0.25, 0.25, 0.25]
        );
        assert_eq!(f64s("radius"), vec![1.25, 1.0, 0.25]);
        assert_eq!(f.arrays["phase"].1, vec![1, 7, 0]);
        assert_eq!(f.arrays["solid"].1, vec![1, 1, 0]);
        let i64s = |name: &str| -> Vec<i64> {
            f.arrays[name]
                .1
                .chunks(8)
                .map(|c| i64::from_le_bytes(c.try_into().unwrap()))
                .collect()
        };
        assert_eq!(i64s("connectivity"), vec![0, 1, 2]);
        assert_eq!(i64s("offsets"), vec![1, 2, 3]);
        if compress {
            insta::assert_snapshot!("vtp_head", head_text(&b));
        }
    }
}

// ---------------------------------------------------------------- legacy VTK reader
// Written from "VTK File Formats", simple legacy formats: STRUCTURED_POINTS, BINARY
// data big-endian.

#[test]
fn legacy_vtk_roundtrip_with_particle_ids() {
    let img = tiny();
    let ids = tiny_ids(&img);
    let mut b = Vec::new();
    cempack::io::legacy_vtk::write(&mut b, &img, &VoxelValues::Phase, Some(&ids)).unwrap();
    // Parse the header line by line.
    let mut pos = 0;
    let mut line = || {
        let e = pos + b[pos..].iter().position(|&c| c == b'\n').unwrap();
        let s = String::from_utf8(b[pos..e].to_vec()).unwrap();
        pos = e + 1;
        s
    };
    let mut header = String::new();
    let mut fields = HashMap::new();
    loop {
        let l = line();
        header += &l;
        header += "\n";
        let mut w = l.split_whitespace();
        if let Some(k) = w.next() {
            fields.insert(k.to_string(), w.collect::<Vec<_>>().join(" "));
        }
        if l == "LOOKUP_TABLE default" {
            break;
        }
    }
    insta::assert_snapshot!("legacy_vtk_header", header);
    assert_eq!(fields["DATASET"], "STRUCTURED_POINTS");
    assert_eq!(fields["DIMENSIONS"], "6 5 4");
    assert_eq!(fields["SPACING"], "0.5 0.5 0.5");
    assert_eq!(fields["CELL_DATA"], "60");
    assert_eq!(fields["SCALARS"], "phase unsigned_char 1");
    let [nx, ny, nz] = img.lattice.dims;
    let n = nx * ny * nz;
    let phase = b[pos..pos + n].to_vec();
    pos += n;
    assert_eq!(b[pos], b'\n');
    pos += 1;
    let rest = &b[pos..];
    let expect = b"SCALARS particle unsigned_int 1\nLOOKUP_TABLE default\n";
    assert!(rest.starts_with(expect));
    let idb = &rest[expect.len()..];
    assert_eq!(idb.len(), 4 * n + 1);
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                let k = x + nx * (y + ny * z);
                assert_eq!(phase[k], at(&img, x, y, z));
                let id = u32::from_be_bytes(idb[4 * k..4 * k + 4].try_into().unwrap());
                assert_eq!(id, ids.ids[img.lattice.index(x, y, z)]);
            }
        }
    }
    insta::assert_snapshot!(
        "legacy_vtk_payload",
        format!("len={} sha256={}", b.len(), sha256(&b))
    );
}

// ---------------------------------------------------------------- TIFF reader
// Written from the TIFF 6.0 specification: header, IFD chain, baseline tags, strips.

struct TiffPage {
    width: usize,
    height: usize,
    bits: u16,
    pixels: Vec<u8>,
    description: Option<String>,
}

fn read_tiff(b: &[u8]) -> Vec<TiffPage> {
    let le = match &b[..2] {
        b"II" => true,
        b"MM" => false,
        _ => panic!("not a TIFF"),
    };
    let u16_at = |i: usize| {
        let a = [b[i], b[i + 1]];
        if le {
            u16::from_le_bytes(a)
        } else {
            u16::from_be_bytes(a)
        }
    };
    let u32_at = |i: usize| {
        let a = [b[i], b[i + 1], b[i + 2], b[i + 3]];
        if le {
            u32::from_le_bytes(a)
        } else {
            u32::from_be_bytes(a)
        }
    };
    assert_eq!(u16_at(2), 42);
    let mut ifd = u32_at(4) as usize;
    let mut pages = Vec::new();
    while ifd != 0 {
        assert_eq!(ifd % 2, 0, "IFD on a word boundary");
        let n = u16_at(ifd) as usize;
        let mut tags: HashMap<u16, Vec<u32>> = HashMap::new();
        let mut description = None;
        let mut last_tag = 0;
        for e in 0..n {
            let p = ifd + 2 + 12 * e;
            let (tag, typ, count) = (u16_at(p), u16_at(p + 2), u32_at(p + 4) as usize);
            assert!(tag > last_tag, "tags sorted ascending");
            last_tag = tag;
            let size = match typ {
                1 | 2 => 1,
                3 => 2,
                4 => 4,
                5 => 8,
                _ => panic!("type {typ}"),
            };
            let at = if size * count <= 4 {
                p + 8
            } else {
                u32_at(p + 8) as usize
            };
            let vals = match typ {
                3 => (0..count).map(|k| u16_at(at + 2 * k) as u32).collect(),
                4 => (0..count).map(|k| u32_at(at + 4 * k)).collect(),
                5 => (0..count)
                    .flat_map(|k| [u32_at(at + 8 * k), u32_at(at + 8 * k + 4)])
                    .collect(),
                2 => {
                    let s = &b[at..at + count];
                    assert_eq!(s[count - 1], 0, "ASCII ends with NUL");
                    description = Some(String::from_utf8(s[..count - 1].to_vec()).unwrap());
                    vec![]
                }
                _ => vec![],
            };
            tags.insert(tag, vals);
        }
        let width = tags[&256][0] as usize;
        let height = tags[&257][0] as usize;
        assert_eq!(tags[&259][0], 1, "uncompressed");
        assert_eq!(tags[&262][0], 1, "BlackIsZero");
        let bits = tags[&258][0] as u16;
        let mut pixels = Vec::new();
        for (o, c) in tags[&273].iter().zip(&tags[&279]) {
            pixels.extend_from_slice(&b[*o as usize..(*o + *c) as usize]);
        }
        assert_eq!(pixels.len(), width * height);
        pages.push(TiffPage {
            width,
            height,
            bits,
            pixels,
            description,
        });
        ifd = u32_at(ifd + 2 + 12 * n) as usize;
    }
    pages
}

#[test]
fn tiff_pages_are_z_slices() {
    let img = tiny();
    for values in [
        VoxelValues::Phase,
        VoxelValues::Solid(SolidPhases::default()),
    ] {
        let mut b = Vec::new();
        cempack::io::tiff::write(&mut b, &img, &values).unwrap();
        let pages = read_tiff(&b);
        let [nx, ny, nz] = img.lattice.dims;
        assert_eq!(pages.len(), nz);
        let lut = values.lut();
        for (z, p) in pages.iter().enumerate() {
            assert_eq!((p.width, p.height, p.bits), (nx, ny, 8));
            for y in 0..ny {
                for x in 0..nx {
                    assert_eq!(
                        p.pixels[y * nx + x],
                        lut[at(&img, x, y, z) as usize],
                        "{x} {y} {z}"
                    );
                }
            }
        }
        let d = pages[0].description.as_deref().unwrap();
        assert!(d.contains("images=3\n") && d.contains("spacing=0.5\n"));
        if values == VoxelValues::Phase {
            insta::assert_snapshot!(
                "tiff_payload",
                format!("len={} sha256={}", b.len(), sha256(&b))
            );
        }
    }
}

// ---------------------------------------------------------------- NumPy (python3)

const NEED_NUMPY: &str = "python3 with numpy is required by the export tests: install it with `python3 -m pip install numpy`";

/// Run a python3 script; fail loudly (never skip) when python3 or numpy is missing.
fn python(script: &str, args: &[&Path]) -> String {
    let out = Command::new("python3")
        .arg("-c")
        .arg(script)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("{NEED_NUMPY} (could not run python3: {e})"));
    let err = String::from_utf8_lossy(&out.stderr);
    if err.contains("No module named 'numpy'") {
        panic!("{NEED_NUMPY}");
    }
    assert!(out.status.success(), "python3 failed: {err}");
    String::from_utf8(out.stdout).unwrap()
}

/// Our voxels in (x, y, z) loops with z fastest, mapped.
fn expected_xyz(img: &PhaseImage, lut: &[u8; 256]) -> String {
    let [nx, ny, nz] = img.lattice.dims;
    let mut v = Vec::new();
    for x in 0..nx {
        for y in 0..ny {
            for z in 0..nz {
                v.push(lut[at(img, x, y, z) as usize].to_string());
            }
        }
    }
    v.join(" ")
}

const NPY_READER: &str = r#"
import sys, numpy as np
a = np.load(sys.argv[1])
assert a.dtype == np.uint8, a.dtype
nx, ny, nz = a.shape
print(nx, ny, nz)
print(" ".join(str(int(a[x, y, z])) for x in range(nx) for y in range(ny) for z in range(nz)))
"#;

#[test]
fn npy_roundtrip_with_numpy() {
    let img = tiny();
    let d = scratch("export_npy");
    for (name, values) in [
        ("p.npy", VoxelValues::Phase),
        (
            "m.npy",
            VoxelValues::Solid(SolidPhases::parse("1,2,3,4").unwrap()),
        ),
    ] {
        let p = d.join(name);
        export::write(
            Format::Npy,
            &p,
            &img,
            None,
            &ExportOptions {
                values: values.clone(),
                ..Default::default()
            },
        )
        .unwrap();
        let out = python(NPY_READER, &[&p]);
        let mut lines = out.lines();
        assert_eq!(lines.next().unwrap(), "5 4 3");
        assert_eq!(lines.next().unwrap(), expected_xyz(&img, &values.lut()));
    }
    let b = std::fs::read(d.join("p.npy")).unwrap();
    let hl = u16::from_le_bytes([b[8], b[9]]) as usize;
    assert_eq!((10 + hl) % 64, 0);
    insta::assert_snapshot!(
        "npy_header",
        String::from_utf8_lossy(&b[10..10 + hl]).into_owned()
    );
    insta::assert_snapshot!(
        "npy_payload",
        format!("len={} sha256={}", b.len(), sha256(&b))
    );
}

const MHD_READER: &str = r#"
import sys, os, json, gzip, numpy as np
hdr = {}
for line in open(sys.argv[1]):
    k, v = line.split("=", 1)
    hdr[k.strip()] = v.strip()
assert hdr["ObjectType"] == "Image" and hdr["NDims"] == "3"
assert hdr["ElementType"] == "MET_UCHAR"
assert list(hdr)[-1] == "ElementDataFile"
dims = [int(t) for t in hdr["DimSize"].split()]
raw = open(os.path.join(os.path.dirname(sys.argv[1]), hdr["ElementDataFile"]), "rb").read()
if hdr["CompressedData"] == "True":
    assert len(raw) == int(hdr["CompressedDataSize"])
    raw = gzip.decompress(raw)
# MetaImage: the first DimSize varies fastest
a = np.frombuffer(raw, dtype=np.uint8).reshape(dims[2], dims[1], dims[0])
side = json.load(open(sys.argv[2]))
assert side["dims"] == dims and side["order"] == "x-fastest", side
print(*dims, hdr["ElementSpacing"], hdr["Offset"], side["values"], side["seed"])
print(" ".join(str(int(a[z, y, x])) for x in range(dims[0]) for y in range(dims[1]) for z in range(dims[2])))
"#;

#[test]
fn raw_mhd_roundtrip_with_numpy() {
    let img = tiny();
    let d = scratch("export_raw");
    for (name, gzip, values) in [
        ("plain.raw", false, VoxelValues::Phase),
        ("zipped.raw.gz", false, VoxelValues::Phase),
        ("mask.mhd", true, VoxelValues::Solid(SolidPhases::default())),
    ] {
        let opts = ExportOptions {
            gzip,
            values: values.clone(),
            seed: Some(42),
            ..Default::default()
        };
        let files = export::write(Format::RawMhd, &d.join(name), &img, None, &opts).unwrap();
        assert_eq!(files.len(), 3);
        let out = python(MHD_READER, &[&files[1], &files[2]]);
        let mut lines = out.lines();
        assert_eq!(
            lines.next().unwrap(),
            format!("5 4 3 0.5 0.5 0.5 0.25 0.25 0.25 {} 42", values.name())
        );
        assert_eq!(lines.next().unwrap(), expected_xyz(&img, &values.lut()));
    }
    insta::assert_snapshot!(
        "mhd_header",
        std::fs::read_to_string(d.join("plain.mhd")).unwrap()
    );
    insta::assert_snapshot!(
        "mhd_header_gzip",
        std::fs::read_to_string(d.join("zipped.mhd")).unwrap()
    );
    let side = std::fs::read_to_string(d.join("mask.raw.json")).unwrap();
    let version = format!("\"cempack_version\": \"{}\"", cempack::VERSION);
    assert!(side.contains(&version));
    insta::assert_snapshot!(
        "raw_sidecar_mask",
        side.replace(&version, "\"cempack_version\": \"[version]\"")
    );
    let raw = std::fs::read(d.join("plain.raw")).unwrap();
    insta::assert_snapshot!(
        "raw_payload",
        format!("len={} sha256={}", raw.len(), sha256(&raw))
    );
}

// ---------------------------------------------------------------- library glue

#[test]
fn format_from_extension_and_names() {
    let cases = [
        ("a.vti", Format::Vti),
        ("a.VTK", Format::LegacyVtk),
        ("a.raw", Format::RawMhd),
        ("a.raw.gz", Format::RawMhd),
        ("a.mhd", Format::RawMhd),
        ("a.npy", Format::Npy),
        ("a.tif", Format::Tiff),
        ("a.tiff", Format::Tiff),
        ("a.vtp", Format::Vtp),
    ];
    for (name, f) in cases {
        assert_eq!(Format::from_extension(name.as_ref()).unwrap(), f, "{name}");
    }
    for bad in ["a.img", "a", "a.gz", "a.png"] {
        let e = Format::from_extension(bad.as_ref())
            .unwrap_err()
            .to_string();
        assert!(e.contains(bad) && e.contains("--format"), "{e}");
    }
    assert_eq!(
        Format::parse_list("vti,npy,tiff,vti").unwrap(),
        vec![Format::Vti, Format::Npy, Format::Tiff]
    );
    assert!(Format::parse_list("vti,png")
        .unwrap_err()
        .to_string()
        .contains("png"));
}

#[test]
fn check_output_fails_before_work() {
    let d = scratch("export_check");
    let e = export::check_output(Format::Vti, &d.join("missing/a.vti"), true).unwrap_err();
    assert!(e.to_string().contains("does not exist"), "{e}");
    assert!(export::check_output(Format::Vti, &d, true)
        .unwrap_err()
        .to_string()
        .contains("folder"));
    std::fs::write(d.join("a.mhd"), "x").unwrap();
    let e = export::check_output(Format::RawMhd, &d.join("a.raw"), false).unwrap_err();
    assert!(
        e.to_string().contains("a.mhd") && e.to_string().contains("--force"),
        "{e}"
    );
    let files = export::check_output(Format::RawMhd, &d.join("a.raw"), true).unwrap();
    assert_eq!(files.len(), 3);
    // nothing was left behind by the check
    let left: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(left, vec![std::ffi::OsString::from("a.mhd")]);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let ro = d.join("ro");
        std::fs::create_dir(&ro).unwrap();
        std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
        // root can write anywhere; only check when the folder really is read-only to us
        if std::fs::write(ro.join("probe"), "x").is_err() {
            let e = export::check_output(Format::Npy, &ro.join("a.npy"), true).unwrap_err();
            assert!(e.to_string().contains("cannot create"), "{e}");
        }
    }
}

#[test]
fn export_rejects_mismatched_particle_image() {
    let img = tiny();
    let p = ParticleImage::empty(Lattice::periodic([5, 4, 4], 0.5));
    let d = scratch("export_mismatch");
    let e = export::write(
        Format::Vti,
        &d.join("a.vti"),
        &img,
        Some(&p),
        &ExportOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("particle image"), "{e}");
    assert!(!d.join("a.vti").exists());
    let e = export::write(
        Format::Vtp,
        &d.join("a.vtp"),
        &img,
        None,
        &ExportOptions::default(),
    )
    .unwrap_err();
    assert!(e.to_string().contains("particle list"), "{e}");
}

// ---------------------------------------------------------------- cempack convert

#[test]
fn convert_cli_every_format() {
    let img = tiny();
    let ids = tiny_ids(&img);
    let d = scratch("export_cli");
    let input = write_img_file(&d, &img);
    let pimg = d.join("tiny.pimg");
    cempack::io::atomic::write_file(&pimg, |w| {
        cempack::io::vcctl::write_pimg(w, &ids, Default::default())
    })
    .unwrap();
    let s = |p: &Path| p.to_string_lossy().into_owned();

    let o = cempack(&[
        "convert",
        &s(&input),
        &s(&d.join("a.vti")),
        "--pimg",
        &s(&pimg),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    check_vti(
        &std::fs::read(d.join("a.vti")).unwrap(),
        &img,
        "phase",
        &VoxelValues::Phase.lut(),
        Some(&ids),
    );

    let o = cempack(&[
        "convert",
        &s(&input),
        &s(&d.join("m.vti")),
        "--solid",
        "cement,gypsum",
        "--no-compress",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let b = std::fs::read(d.join("m.vti")).unwrap();
    assert!(!head_text(&b).contains("compressor"));
    let mut lut = [0u8; 256];
    lut[1] = 1;
    lut[7] = 1;
    check_vti(&b, &img, "solid", &lut, None);

    let o = cempack(&[
        "convert",
        &s(&input),
        &s(&d.join("t.dat")),
        "--format",
        "tiff",
        "--mask",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let pages = read_tiff(&std::fs::read(d.join("t.dat")).unwrap());
    assert_eq!(pages.len(), 3);
    assert_eq!(pages[1].pixels[2 * 5 + 3], (at(&img, 3, 2, 1) != 0) as u8);

    for name in ["a.vtk", "a.npy", "a.raw.gz", "a.tif"] {
        let o = cempack(&["convert", &s(&input), &s(&d.join(name))]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
    }
    assert!(
        d.join("a.raw.gz").exists() && d.join("a.mhd").exists() && d.join("a.raw.json").exists()
    );
    let out = python(NPY_READER, &[&d.join("a.npy")]);
    assert_eq!(
        out.lines().nth(1).unwrap(),
        expected_xyz(&img, &VoxelValues::Phase.lut())
    );

    // particle list -> vtp
    let ps = vec![Particle {
        id: 2,
        phase: 1,
        centre: [1.0, 2.0, 3.0],
        diameter: 3,
        voxels: 19,
    }];
    let csv = d.join("tiny.particles.csv");
    cempack::io::atomic::write_file(&csv, |w| cempack::io::particles::write(w, &ps)).unwrap();
    let o = cempack(&[
        "convert",
        &s(&csv),
        &s(&d.join("p.vtp")),
        "--resolution-um",
        "2",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let f = read_vtk_xml(&std::fs::read(d.join("p.vtp")).unwrap());
    let r: Vec<f64> = f.arrays["radius"]
        .1
        .chunks(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect();
    assert_eq!(r, vec![3.0]);
    // .img IN + --particles: the resolution comes from the image (0.5)
    let o = cempack(&[
        "convert",
        &s(&input),
        &s(&d.join("q.vtp")),
        "--particles",
        &s(&csv),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let f = read_vtk_xml(&std::fs::read(d.join("q.vtp")).unwrap());
    assert_eq!(f.arrays["radius"].1, 0.75f64.to_le_bytes().to_vec());
}

#[test]
fn convert_cli_errors_leave_no_output() {
    let img = tiny();
    let d = scratch("export_cli_err");
    let input = write_img_file(&d, &img);
    let s = |p: &Path| p.to_string_lossy().into_owned();
    let fails = |args: &[&str], want: &str| {
        let o = cempack(args);
        assert_eq!(o.status.code(), Some(2), "{args:?} should fail");
        let e = stderr(&o);
        assert!(e.contains(want), "{args:?}: expected `{want}` in: {e}");
    };
    fails(
        &["convert", &s(&input), &s(&d.join("no/dir/a.vti"))],
        "does not exist",
    );
    fails(
        &["convert", &s(&input), &s(&d.join("a.png"))],
        "cannot tell the format",
    );
    fails(
        &[
            "convert",
            &s(&input),
            &s(&d.join("a.vti")),
            "--solid",
            "cement,kryptonite",
        ],
        "kryptonite",
    );
    fails(
        &[
            "convert",
            &s(&input),
            &s(&d.join("a.npy")),
            "--pimg",
            &s(&input),
        ],
        "--pimg",
    );
    fails(
        &["convert", &s(&input), &s(&d.join("a.vtp"))],
        "particle list",
    );
    // a malformed input names the file and line, and writes nothing
    let bad = d.join("bad.img");
    std::fs::write(
        &bad,
        "Version: 7.0\nX_Size: 2\nY_Size: 1\nZ_Size: 1\nImage_Resolution: 1.00\n1\nx\n",
    )
    .unwrap();
    fails(&["convert", &s(&bad), &s(&d.join("b.vti"))], "bad.img:7");
    let mut names: Vec<String> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, vec!["bad.img", "tiny.img"]);
    // an existing output needs --force
    std::fs::write(d.join("e.vti"), "old").unwrap();
    fails(&["convert", &s(&input), &s(&d.join("e.vti"))], "--force");
    assert_eq!(std::fs::read_to_string(d.join("e.vti")).unwrap(), "old");
    let o = cempack(&["convert", &s(&input), &s(&d.join("e.vti")), "--force"]);
    assert!(o.status.success(), "{}", stderr(&o));
    check_vti(
        &std::fs::read(d.join("e.vti")).unwrap(),
        &img,
        "phase",
        &VoxelValues::Phase.lut(),
        None,
    );
}

#[test]
fn vti_bytes_do_not_depend_on_thread_count() {
    let lattice = Lattice::periodic([64, 48, 40], 1.0);
    let mut rng = cempack::rng::stream(3, "export-threads");
    let voxels = (0..lattice.len())
        .map(|_| [0u8, 0, 1, 2, 7][rand::Rng::random_range(&mut rng, 0..5)])
        .collect();
    let img = PhaseImage { lattice, voxels };
    let o = XmlOptions {
        block_size: 4096,
        ..Default::default()
    };
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| vti_bytes(&img, &VoxelValues::Phase, None, o))
    };
    let one = run(1);
    check_vti(&one, &img, "phase", &VoxelValues::Phase.lut(), None);
    assert_eq!(one, run(2));
    assert_eq!(one, run(3));
}
