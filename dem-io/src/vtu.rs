//! VTK XML unstructured grids (`.vtu`) for ParaView, a `.pvd` collection listing a
//! series with its times, and a reader of our own `.vtu` for round trips.
//!
//! Each grain is a point (its centre) and a `VTK_VERTEX` cell; point data: `id`
//! (UInt64), `type` (UInt32), `radius`, `mass`, `velocity` (3), `omega` (3), `force`
//! (3), `torque` (3), all Float64 and stored in binary (base64), so values round-trip
//! bitwise. A VTU file does not carry the box: give one when converting from it.
//! In ParaView, glyph the points with spheres scaled by `radius` (Scale Factor 2 for
//! diameters: the Sphere glyph has radius 0.5).

use crate::state::safe_capacity;
use dem_core::{Grains, Vec3};
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use thiserror::Error;
use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataSet, IOBuffer, Piece,
    UnstructuredGridPiece, Version, VertexNumbers, Vtk,
};

/// What can go wrong with VTU and PVD files.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum VtuError {
    /// vtkio could not write or parse the XML.
    #[error("{path}: VTK XML: {message}")]
    Vtk {
        /// The path (or `<stream>`).
        path: String,
        /// vtkio's message.
        message: String,
    },
    /// The file is valid VTK but not what this reader understands.
    #[error("{path}: {message}")]
    Content {
        /// The path (or `<stream>`).
        path: String,
        /// What is missing or wrong.
        message: String,
    },
    /// Reading or writing failed.
    #[error("{path}: {message}")]
    Io {
        /// The path.
        path: String,
        /// The system's message.
        message: String,
    },
}

fn io(path: &Path, e: std::io::Error) -> VtuError {
    VtuError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

fn flat(v: &[Vec3]) -> Vec<f64> {
    v.iter().flat_map(|p| [p.x, p.y, p.z]).collect()
}

/// The grains as a vtkio model.
pub fn grains_to_vtk(grains: &Grains) -> Vtk {
    let n = grains.len() as u64;
    let point = vec![
        Attribute::scalars("id", 1).with_data(IOBuffer::U64(grains.id.clone())),
        Attribute::scalars("type", 1).with_data(IOBuffer::U32(grains.grain_type.clone())),
        Attribute::scalars("radius", 1).with_data(IOBuffer::F64(grains.radius.clone())),
        Attribute::scalars("mass", 1).with_data(IOBuffer::F64(grains.mass.clone())),
        Attribute::vectors("velocity").with_data(IOBuffer::F64(flat(&grains.velocity))),
        Attribute::vectors("omega").with_data(IOBuffer::F64(flat(&grains.spin))),
        Attribute::vectors("force").with_data(IOBuffer::F64(flat(&grains.force))),
        Attribute::vectors("torque").with_data(IOBuffer::F64(flat(&grains.torque))),
    ];
    let piece = UnstructuredGridPiece {
        points: IOBuffer::F64(flat(&grains.position)),
        cells: Cells {
            cell_verts: VertexNumbers::XML {
                connectivity: (0..n).collect(),
                offsets: (1..=n).collect(),
            },
            types: vec![CellType::Vertex; grains.len()],
        },
        data: Attributes {
            point,
            cell: Vec::new(),
        },
    };
    Vtk {
        version: Version::new((1, 0)),
        title: String::new(),
        byte_order: ByteOrder::LittleEndian,
        data: DataSet::inline(piece),
        file_path: None,
    }
}

/// Writes the grains as a `.vtu` document into `out`.
pub fn write_vtu(out: impl Write, grains: &Grains) -> Result<(), VtuError> {
    grains_to_vtk(grains)
        .write_xml(out)
        .map_err(|e| VtuError::Vtk {
            path: "<stream>".into(),
            message: e.to_string(),
        })
}

/// Writes the grains to a `.vtu` file (atomically: a temporary file renamed).
pub fn write_vtu_file(path: impl AsRef<Path>, grains: &Grains) -> Result<(), VtuError> {
    let path = path.as_ref();
    let mut buf = Vec::new();
    write_vtu(&mut buf, grains).map_err(|e| match e {
        VtuError::Vtk { message, .. } => VtuError::Vtk {
            path: path.display().to_string(),
            message,
        },
        e => e,
    })?;
    crate::atomic::write_atomically(path, &buf).map_err(|e| io(path, e))
}

/// Reads grains from a `.vtu` document as written by [`write_vtu`] (`id`, `radius`,
/// `mass` required; other arrays optional, zero when missing). Positions and arrays
/// in Float32 are widened.
pub fn read_vtu(input: impl BufRead) -> Result<Grains, VtuError> {
    read_vtu_named(input, "<stream>")
}

/// Reads grains from a `.vtu` file.
pub fn read_vtu_file(path: impl AsRef<Path>) -> Result<Grains, VtuError> {
    let path = path.as_ref();
    let file = std::fs::File::open(path).map_err(|e| io(path, e))?;
    read_vtu_named(std::io::BufReader::new(file), &path.display().to_string())
}

fn read_vtu_named(input: impl BufRead, name: &str) -> Result<Grains, VtuError> {
    let content = |message: String| VtuError::Content {
        path: name.to_string(),
        message,
    };
    // vtkio's XML layer is not hardened against every malformed input; contain any
    // panic so that a bad file is an error, never a crash.
    let parsed = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| Vtk::parse_xml(input)))
        .map_err(|_| content("malformed VTK XML (the parser gave up)".into()))?
        .map_err(|e| VtuError::Vtk {
            path: name.to_string(),
            message: e.to_string(),
        })?;
    let DataSet::UnstructuredGrid { pieces, .. } = parsed.data else {
        return Err(content("not an UnstructuredGrid".into()));
    };
    let mut grains = Grains::new();
    for piece in pieces {
        let Piece::Inline(piece) = piece else {
            return Err(content("only inline pieces are read".into()));
        };
        append_piece(&mut grains, *piece).map_err(content)?;
    }
    Ok(grains)
}

fn to_f64(buf: IOBuffer, what: &str) -> Result<Vec<f64>, String> {
    match buf {
        IOBuffer::F64(v) => Ok(v),
        IOBuffer::F32(v) => Ok(v.into_iter().map(f64::from).collect()),
        other => other
            .cast_into::<f64>()
            .ok_or_else(|| format!("array `{what}` is not numeric")),
    }
}

fn append_piece(grains: &mut Grains, piece: UnstructuredGridPiece) -> Result<(), String> {
    let points = to_f64(piece.points, "points")?;
    if points.len() % 3 != 0 {
        return Err(format!(
            "{} point coordinates, not a multiple of 3",
            points.len()
        ));
    }
    let n = points.len() / 3;
    let mut arrays: Vec<(String, IOBuffer)> = Vec::new();
    for a in piece.data.point {
        if let Attribute::DataArray(d) = a {
            arrays.push((d.name, d.data));
        }
    }
    let mut take = |name: &str| -> Option<IOBuffer> {
        arrays
            .iter()
            .position(|(k, _)| k == name)
            .map(|i| arrays.swap_remove(i).1)
    };
    let scalars = |buf: Option<IOBuffer>, name: &str, required: bool| -> Result<Vec<f64>, String> {
        match buf {
            Some(b) => {
                let v = to_f64(b, name)?;
                if v.len() != n {
                    return Err(format!(
                        "array `{name}` has {} values for {n} points",
                        v.len()
                    ));
                }
                Ok(v)
            }
            None if required => Err(format!("point data `{name}` is missing")),
            None => Ok(vec![0.0; n]),
        }
    };
    let vectors = |buf: Option<IOBuffer>, name: &str| -> Result<Vec<Vec3>, String> {
        match buf {
            Some(b) => {
                let v = to_f64(b, name)?;
                if v.len() != 3 * n {
                    return Err(format!(
                        "array `{name}` has {} values for {n} points × 3",
                        v.len()
                    ));
                }
                Ok(v.chunks_exact(3)
                    .map(|c| Vec3::new(c[0], c[1], c[2]))
                    .collect())
            }
            None => Ok(vec![Vec3::zeros(); n]),
        }
    };
    let ids: Vec<u64> = match take("id") {
        Some(b) => b
            .cast_into::<u64>()
            .ok_or_else(|| "array `id` is not of non-negative integers".to_string())?,
        None => return Err("point data `id` is missing".into()),
    };
    if ids.len() != n {
        return Err(format!(
            "array `id` has {} values for {n} points",
            ids.len()
        ));
    }
    let types: Vec<u32> = match take("type") {
        Some(b) => b
            .cast_into::<u32>()
            .ok_or_else(|| "array `type` is not of non-negative integers".to_string())?,
        None => vec![1; n],
    };
    if types.len() != n {
        return Err(format!(
            "array `type` has {} values for {n} points",
            types.len()
        ));
    }
    let radius = scalars(take("radius"), "radius", true)?;
    let mass = scalars(take("mass"), "mass", true)?;
    let velocity = vectors(take("velocity"), "velocity")?;
    let spin = vectors(take("omega"), "omega")?;
    let force = vectors(take("force"), "force")?;
    let torque = vectors(take("torque"), "torque")?;
    grains.id.reserve(safe_capacity(n as u64));
    for i in 0..n {
        grains.id.push(ids[i]);
        grains.grain_type.push(types[i]);
        grains.radius.push(radius[i]);
        grains.mass.push(mass[i]);
        grains.inverse_inertia.push(0.0);
        grains.position.push(Vec3::new(
            points[3 * i],
            points[3 * i + 1],
            points[3 * i + 2],
        ));
        grains.velocity.push(velocity[i]);
        grains.spin.push(spin[i]);
        grains.force.push(force[i]);
        grains.torque.push(torque[i]);
    }
    grains.refresh_inertia();
    Ok(())
}

/// A ParaView collection (`.pvd`) of a series of `.vtu` files with their times,
/// rewritten atomically after each added file so it is valid after a crash.
#[derive(Debug, Clone, PartialEq)]
pub struct PvdWriter {
    path: PathBuf,
    entries: Vec<(f64, String)>,
}

impl PvdWriter {
    /// A collection to be written at `path` (nothing is written until [`add`](Self::add)).
    pub fn new(path: impl AsRef<Path>) -> Self {
        Self {
            path: path.as_ref().to_path_buf(),
            entries: Vec::new(),
        }
    }

    /// Continues an existing collection (its entries are kept), or starts a new one.
    pub fn resume(path: impl AsRef<Path>) -> Result<Self, VtuError> {
        let path = path.as_ref();
        let entries = if path.exists() {
            read_pvd(path)?
        } else {
            Vec::new()
        };
        Ok(Self {
            path: path.to_path_buf(),
            entries,
        })
    }

    /// Adds a file (a path relative to the `.pvd`'s directory) at time `time` and
    /// rewrites the collection.
    pub fn add(&mut self, time: f64, file: impl Into<String>) -> Result<(), VtuError> {
        self.entries.push((time, file.into()));
        let text = pvd_text(&self.entries);
        crate::atomic::write_atomically(&self.path, text.as_bytes()).map_err(|e| io(&self.path, e))
    }

    /// The entries `(time, file)` so far.
    pub fn entries(&self) -> &[(f64, String)] {
        &self.entries
    }
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('"', "&quot;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn xml_unescape(s: &str) -> String {
    s.replace("&quot;", "\"")
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&amp;", "&")
}

/// The text of a `.pvd` collection.
pub fn pvd_text(entries: &[(f64, String)]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
    );
    for (t, f) in entries {
        s.push_str(&format!(
            "    <DataSet timestep=\"{t:?}\" group=\"\" part=\"0\" file=\"{}\"/>\n",
            xml_escape(f)
        ));
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    s
}

/// Reads the `(time, file)` entries of a `.pvd` collection.
pub fn read_pvd(path: impl AsRef<Path>) -> Result<Vec<(f64, String)>, VtuError> {
    let path = path.as_ref();
    let text = std::fs::read_to_string(path).map_err(|e| io(path, e))?;
    parse_pvd(&text).map_err(|message| VtuError::Content {
        path: path.display().to_string(),
        message,
    })
}

/// Parses the text of a `.pvd` collection.
pub fn parse_pvd(text: &str) -> Result<Vec<(f64, String)>, String> {
    let attr = |tag: &str, name: &str| -> Option<String> {
        let key = format!("{name}=\"");
        let start = tag.find(&key)? + key.len();
        let end = tag[start..].find('"')? + start;
        Some(xml_unescape(&tag[start..end]))
    };
    let mut out = Vec::new();
    for (k, tag) in text.split("<DataSet").skip(1).enumerate() {
        let tag = tag.split('>').next().unwrap_or("");
        let time = attr(tag, "timestep")
            .and_then(|t| t.parse::<f64>().ok())
            .ok_or_else(|| format!("DataSet {k} has no numeric timestep"))?;
        let file = attr(tag, "file").ok_or_else(|| format!("DataSet {k} has no file"))?;
        out.push((time, file));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use dem_core::Grain;

    fn sample() -> Grains {
        let mut g = Grains::new();
        for k in 0..4u64 {
            let mut grain = Grain::at_rest(
                k + 1,
                k as u32 + 1,
                0.5 * (k + 1) as f64,
                1.0 / 3.0 + k as f64,
                Vec3::new(0.1 * k as f64, 1.0 / 7.0, 1e-300),
            );
            grain.velocity = Vec3::new(1.0, -2.0, 3.0e9);
            grain.spin = Vec3::new(-0.0, 5e-324, 1.0 / 3.0);
            g.push(grain);
            g.force[k as usize] = Vec3::new(k as f64, 0.5, -0.25);
            g.torque[k as usize] = Vec3::new(1.0 / 9.0, 0.0, 2.0);
        }
        g
    }

    #[test]
    fn vtu_round_trip_is_bitwise() {
        let g = sample();
        let mut buf = Vec::new();
        write_vtu(&mut buf, &g).unwrap();
        let text = String::from_utf8(buf.clone()).unwrap();
        assert!(text.contains("UnstructuredGrid"));
        assert!(text.contains("Name=\"radius\""));
        let back = read_vtu(buf.as_slice()).unwrap();
        assert_eq!(back, g);
        assert_eq!(back.spin[0].x.to_bits(), (-0.0f64).to_bits());
        let empty = Grains::new();
        let mut buf = Vec::new();
        write_vtu(&mut buf, &empty).unwrap();
        assert_eq!(read_vtu(buf.as_slice()).unwrap(), empty);
    }

    #[test]
    fn pvd_series() {
        let dir = tempfile::tempdir().unwrap();
        let g = sample();
        let pvd = dir.path().join("grains.pvd");
        let mut series = PvdWriter::new(&pvd);
        for (k, t) in [0.0, 0.5, 1.25].iter().enumerate() {
            let name = format!("grains-{k:06}.vtu");
            write_vtu_file(dir.path().join(&name), &g).unwrap();
            series.add(*t, name).unwrap();
        }
        let entries = read_pvd(&pvd).unwrap();
        assert_eq!(entries, series.entries());
        assert_eq!(entries[2], (1.25, "grains-000002.vtu".to_string()));
        let mut resumed = PvdWriter::resume(&pvd).unwrap();
        resumed.add(2.0, "a&b.vtu").unwrap();
        assert_eq!(read_pvd(&pvd).unwrap()[3].1, "a&b.vtu");
        assert_eq!(
            read_vtu_file(dir.path().join("grains-000001.vtu")).unwrap(),
            g
        );
    }

    #[test]
    fn bad_vtu_is_an_error() {
        assert!(read_vtu("not xml".as_bytes()).is_err());
        assert!(read_vtu("<VTKFile type=\"PolyData\"></VTKFile>".as_bytes()).is_err());
        let e = read_vtu_file("/nonexistent.vtu").unwrap_err();
        assert!(e.to_string().contains("/nonexistent.vtu"));
    }
}
