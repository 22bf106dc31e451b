//! The original 3D-EPN dataset's binary grid files.
//!
//! Both `.sdf` (partial TSDF inputs) and `.df` (complete DF targets) are: three
//! little-endian `u64` (X, Y, Z), then `X·Y·Z` little-endian `f32`, x fastest. Unknown
//! voxels in `.sdf` are `-inf`. Reading validates the header against the file size
//! so a truncated, oversized or garbage file is rejected with a message, never a panic
//! or an absurd allocation.

use std::io::{Read, Write};
use std::path::Path;

use super::Grid;

/// Largest side accepted when reading (the service works up to 128³; 512 leaves room).
pub const MAX_DIM: u64 = 512;
const HEADER_BYTES: usize = 24;

/// Errors reading or writing grid files.
#[derive(Debug, thiserror::Error)]
pub enum GridFileError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("grid file is {len} bytes, shorter than its 24-byte header")]
    TooShort { len: usize },
    #[error("grid file header has dims {dims:?}: each must be between 1 and {max}")]
    BadDims { dims: [u64; 3], max: u64 },
    #[error(
        "grid file with dims {dims:?} needs {expected} bytes of voxels but has {actual} \
         (file {kind})"
    )]
    SizeMismatch {
        dims: [u64; 3],
        expected: usize,
        actual: usize,
        kind: &'static str,
    },
    #[error("grid file has a NaN voxel at index {index}")]
    NaN { index: usize },
}

/// Parses a grid from the bytes of a `.sdf` / `.df` file. NaN voxels are rejected;
/// `±inf` is kept (`-inf` marks unknown voxels in `.sdf`).
pub fn parse_grid(bytes: &[u8]) -> Result<Grid<f32>, GridFileError> {
    if bytes.len() < HEADER_BYTES {
        return Err(GridFileError::TooShort { len: bytes.len() });
    }
    let dims = header_dims(bytes)?;
    let n = (dims[0] * dims[1] * dims[2]) as usize;
    let expected = n * 4;
    let actual = bytes.len() - HEADER_BYTES;
    if actual != expected {
        let kind = if actual < expected {
            "truncated"
        } else {
            "has trailing bytes"
        };
        return Err(GridFileError::SizeMismatch {
            dims,
            expected,
            actual,
            kind,
        });
    }
    let mut data = Vec::with_capacity(n);
    for (i, c) in bytes[HEADER_BYTES..].chunks_exact(4).enumerate() {
        let v = f32::from_le_bytes(c.try_into().unwrap());
        if v.is_nan() {
            return Err(GridFileError::NaN { index: i });
        }
        data.push(v);
    }
    let dims = [dims[0] as usize, dims[1] as usize, dims[2] as usize];
    Ok(Grid::from_vec(dims, data).expect("length checked"))
}

/// The dims of a header (the first 24 bytes), each checked against [`MAX_DIM`].
fn header_dims(bytes: &[u8]) -> Result<[u64; 3], GridFileError> {
    let mut dims = [0u64; 3];
    for (a, d) in dims.iter_mut().enumerate() {
        *d = u64::from_le_bytes(bytes[a * 8..a * 8 + 8].try_into().unwrap());
    }
    if dims.iter().any(|&d| d == 0 || d > MAX_DIM) {
        return Err(GridFileError::BadDims { dims, max: MAX_DIM });
    }
    Ok(dims)
}

/// Serialises a grid in the `.sdf` / `.df` layout.
pub fn encode_grid(grid: &Grid<f32>) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER_BYTES + grid.len() * 4);
    for d in grid.dims() {
        out.extend_from_slice(&(d as u64).to_le_bytes());
    }
    for v in grid.data() {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// Reads a `.sdf` or `.df` file. The header and the file size are checked before the
/// voxels are read, so a huge or lying file costs no memory. Errors name the file.
pub fn read_grid(path: impl AsRef<Path>) -> Result<Grid<f32>, GridFileError> {
    let path = path.as_ref();
    let name = || path.display().to_string();
    let wrap = |e: GridFileError| match e {
        GridFileError::Io { .. } => e,
        e => GridFileError::Io {
            path: name(),
            source: std::io::Error::new(std::io::ErrorKind::InvalidData, e.to_string()),
        },
    };
    let io = |source| GridFileError::Io {
        path: name(),
        source,
    };
    let mut f = std::fs::File::open(path).map_err(io)?;
    let len = f.metadata().map_err(io)?.len() as usize;
    let mut head = [0u8; HEADER_BYTES];
    if len < HEADER_BYTES {
        return Err(wrap(GridFileError::TooShort { len }));
    }
    f.read_exact(&mut head).map_err(io)?;
    let dims = header_dims(&head).map_err(wrap)?;
    let expected = (dims[0] * dims[1] * dims[2]) as usize * 4;
    let actual = len - HEADER_BYTES;
    if actual != expected {
        let kind = if actual < expected {
            "truncated"
        } else {
            "has trailing bytes"
        };
        return Err(wrap(GridFileError::SizeMismatch {
            dims,
            expected,
            actual,
            kind,
        }));
    }
    let mut bytes = head.to_vec();
    bytes.reserve_exact(expected);
    f.read_to_end(&mut bytes).map_err(io)?;
    parse_grid(&bytes).map_err(wrap)
}

/// Writes a grid as a `.sdf` / `.df` file.
pub fn write_grid(path: impl AsRef<Path>, grid: &Grid<f32>) -> Result<(), GridFileError> {
    let path = path.as_ref();
    let io = |source| GridFileError::Io {
        path: path.display().to_string(),
        source,
    };
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).map_err(io)?);
    f.write_all(&encode_grid(grid)).map_err(io)?;
    f.flush().map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(d: [u64; 3]) -> Vec<u8> {
        d.iter().flat_map(|v| v.to_le_bytes()).collect()
    }

    #[test]
    fn hand_built_file_reads_known_values() {
        let mut b = header([2, 1, 2]);
        for v in [0.5f32, 1.0, f32::NEG_INFINITY, 3.0] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        let g = parse_grid(&b).unwrap();
        assert_eq!(g.dims(), [2, 1, 2]);
        assert_eq!(*g.get(0, 0, 0), 0.5);
        assert_eq!(*g.get(1, 0, 0), 1.0);
        assert_eq!(*g.get(0, 0, 1), f32::NEG_INFINITY);
        assert_eq!(*g.get(1, 0, 1), 3.0);
    }

    #[test]
    fn round_trip_through_a_file() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.sdf");
        let data: Vec<f32> = (0..4 * 5 * 6)
            .map(|i| {
                if i % 7 == 0 {
                    f32::NEG_INFINITY
                } else {
                    i as f32 * 0.1
                }
            })
            .collect();
        let g = Grid::from_vec([4, 5, 6], data).unwrap();
        write_grid(&p, &g).unwrap();
        assert_eq!(std::fs::metadata(&p).unwrap().len(), 24 + 120 * 4);
        assert_eq!(read_grid(&p).unwrap(), g);
    }

    #[test]
    fn bad_files_are_rejected_with_reasons() {
        assert!(matches!(
            parse_grid(&[1, 2, 3]),
            Err(GridFileError::TooShort { .. })
        ));
        let e = parse_grid(&header([0, 4, 4])).unwrap_err();
        assert!(e.to_string().contains("between 1 and"), "{e}");
        let e = parse_grid(&header([u64::MAX, 1, 1])).unwrap_err();
        assert!(matches!(e, GridFileError::BadDims { .. }));
        let mut t = header([2, 2, 2]);
        t.extend_from_slice(&[0u8; 12]);
        let e = parse_grid(&t).unwrap_err();
        assert!(e.to_string().contains("truncated"), "{e}");
        let mut o = header([1, 1, 1]);
        o.extend_from_slice(&[0u8; 8]);
        assert!(parse_grid(&o).unwrap_err().to_string().contains("trailing"));
        let mut n = header([1, 1, 1]);
        n.extend_from_slice(&f32::NAN.to_le_bytes());
        assert!(matches!(
            parse_grid(&n),
            Err(GridFileError::NaN { index: 0 })
        ));
        // Garbage: random text is read as absurd dims.
        let g = b"this is not a grid file at all, just some text".to_vec();
        assert!(parse_grid(&g).is_err());
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("nope.df");
        assert!(
            read_grid(&missing)
                .unwrap_err()
                .to_string()
                .contains("nope.df")
        );
    }
}
