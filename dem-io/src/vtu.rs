//! VTK XML unstructured grids (`.vtu`) for ParaView, a `.pvd` collection listing a
//! series with its times, and a reader of our own `.vtu` for round trips.
//!
//! Each grain is a point (its centre) and a `VTK_VERTEX` cell; point data: `id`
//! (UInt64), `type` (UInt32), `radius`, `mass`, `velocity` (3), `omega` (3), `force`
//! (3), `torque` (3), all Float64 and stored in binary (base64 of a UInt64 byte count
//! and the little-endian values), so values round-trip bitwise. A VTU file does not
//! carry the box: give one when converting from it.
//! In ParaView, glyph the points with spheres scaled by `radius` (Scale Factor 2 for
//! diameters: the Sphere glyph has radius 0.5).
//!
//! The writer builds the XML itself (a fixed layout); the reader parses with quick-xml
//! and reads inline `binary` (uncompressed, UInt32 or UInt64 headers, either byte
//! order) and `ascii` arrays of any VTK number type, so files of other writers that
//! store grains this way read too.

use crate::state::safe_capacity;
use base64::Engine as _;
use base64::engine::general_purpose::STANDARD as BASE64;
use dem_core::{Grains, Vec3};
use quick_xml::events::{BytesStart, Event};
use std::fmt::Write as _;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// What can go wrong with VTU and PVD files.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum VtuError {
    /// The XML is malformed, or not a VTK file.
    #[error("{path}: VTK XML: {message}")]
    Vtk {
        /// The path (or `<stream>`).
        path: String,
        /// What is wrong.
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

/// VTK's cell type of a single point.
const VTK_VERTEX: u8 = 1;

/// Appends a `binary` `DataArray`: base64 of the byte count (UInt64) and the bytes.
fn data_array(
    xml: &mut String,
    vtk_type: &str,
    name: Option<&str>,
    components: usize,
    bytes: &[u8],
) {
    let mut block = Vec::with_capacity(8 + bytes.len());
    block.extend_from_slice(&(bytes.len() as u64).to_le_bytes());
    block.extend_from_slice(bytes);
    let _ = write!(xml, "<DataArray type=\"{vtk_type}\"");
    if let Some(name) = name {
        let _ = write!(xml, " Name=\"{name}\"");
    }
    let _ = write!(
        xml,
        " format=\"binary\" NumberOfComponents=\"{components}\">{}</DataArray>",
        BASE64.encode(&block)
    );
}

fn le_f64(values: &[f64]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn le_vec3(values: &[Vec3]) -> Vec<u8> {
    values
        .iter()
        .flat_map(|v| [v.x, v.y, v.z])
        .flat_map(f64::to_le_bytes)
        .collect()
}

/// The grains as a `.vtu` document.
pub fn vtu_text(grains: &Grains) -> String {
    let n = grains.len();
    let mut xml = String::from(
        "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\"><UnstructuredGrid>",
    );
    // no NumberOfCells attribute for no cells (it defaults to 0), as vtkio wrote it
    let cells = if n > 0 {
        format!(" NumberOfCells=\"{n}\"")
    } else {
        String::new()
    };
    let _ = write!(
        xml,
        "<Piece NumberOfPoints=\"{n}\"{cells} NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\" NumberOfVerts=\"0\">"
    );
    xml.push_str("<PointData Scalars=\"id\" Vectors=\"velocity\">");
    let ids: Vec<u8> = grains.id.iter().flat_map(|v| v.to_le_bytes()).collect();
    data_array(&mut xml, "UInt64", Some("id"), 1, &ids);
    let types: Vec<u8> = grains
        .grain_type
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    data_array(&mut xml, "UInt32", Some("type"), 1, &types);
    data_array(
        &mut xml,
        "Float64",
        Some("radius"),
        1,
        &le_f64(&grains.radius),
    );
    data_array(&mut xml, "Float64", Some("mass"), 1, &le_f64(&grains.mass));
    for (name, v) in [
        ("velocity", &grains.velocity),
        ("omega", &grains.spin),
        ("force", &grains.force),
        ("torque", &grains.torque),
    ] {
        data_array(&mut xml, "Float64", Some(name), 3, &le_vec3(v));
    }
    xml.push_str("</PointData><CellData/><Points>");
    data_array(&mut xml, "Float64", None, 3, &le_vec3(&grains.position));
    xml.push_str("</Points><Cells>");
    let connectivity: Vec<u8> = (0..n as u64).flat_map(u64::to_le_bytes).collect();
    data_array(&mut xml, "UInt64", Some("connectivity"), 1, &connectivity);
    let offsets: Vec<u8> = (1..=n as u64).flat_map(u64::to_le_bytes).collect();
    data_array(&mut xml, "UInt64", Some("offsets"), 1, &offsets);
    data_array(&mut xml, "UInt8", Some("types"), 1, &vec![VTK_VERTEX; n]);
    xml.push_str("</Cells></Piece></UnstructuredGrid></VTKFile>");
    xml
}

/// Writes the grains as a `.vtu` document into `out`.
pub fn write_vtu(mut out: impl Write, grains: &Grains) -> Result<(), VtuError> {
    out.write_all(vtu_text(grains).as_bytes())
        .map_err(|e| VtuError::Io {
            path: "<stream>".into(),
            message: e.to_string(),
        })
}

/// Writes the grains to a `.vtu` file (atomically: a temporary file renamed).
pub fn write_vtu_file(path: impl AsRef<Path>, grains: &Grains) -> Result<(), VtuError> {
    let path = path.as_ref();
    crate::atomic::write_atomically(path, vtu_text(grains).as_bytes()).map_err(|e| io(path, e))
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

fn read_vtu_named(mut input: impl BufRead, name: &str) -> Result<Grains, VtuError> {
    let mut text = String::new();
    input.read_to_string(&mut text).map_err(|e| VtuError::Io {
        path: name.to_string(),
        message: e.to_string(),
    })?;
    parse_vtu(&text).map_err(|e| match e {
        ParseError::Xml(message) => VtuError::Vtk {
            path: name.to_string(),
            message,
        },
        ParseError::Content(message) => VtuError::Content {
            path: name.to_string(),
            message,
        },
    })
}

/// Why a `.vtu` text was not read: bad XML, or XML that does not hold grains.
enum ParseError {
    Xml(String),
    Content(String),
}

/// The numbers of one `DataArray`, in the widest type of their kind.
enum Numbers {
    Float(Vec<f64>),
    Unsigned(Vec<u64>),
    Signed(Vec<i64>),
}

impl Numbers {
    fn len(&self) -> usize {
        match self {
            Numbers::Float(v) => v.len(),
            Numbers::Unsigned(v) => v.len(),
            Numbers::Signed(v) => v.len(),
        }
    }

    fn to_f64(&self) -> Vec<f64> {
        match self {
            Numbers::Float(v) => v.clone(),
            Numbers::Unsigned(v) => v.iter().map(|&x| x as f64).collect(),
            Numbers::Signed(v) => v.iter().map(|&x| x as f64).collect(),
        }
    }

    /// The values as non-negative integers (None if any is not one).
    fn to_u64(&self) -> Option<Vec<u64>> {
        match self {
            Numbers::Unsigned(v) => Some(v.clone()),
            Numbers::Signed(v) => v.iter().map(|&x| u64::try_from(x).ok()).collect(),
            Numbers::Float(_) => None,
        }
    }
}

/// A VTK number type: its size in bytes and how its bytes read.
#[derive(Clone, Copy)]
enum Scalar {
    Float(usize),
    Unsigned(usize),
    Signed(usize),
}

impl Scalar {
    fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "Float32" => Scalar::Float(4),
            "Float64" => Scalar::Float(8),
            "UInt8" => Scalar::Unsigned(1),
            "UInt16" => Scalar::Unsigned(2),
            "UInt32" => Scalar::Unsigned(4),
            "UInt64" => Scalar::Unsigned(8),
            "Int8" => Scalar::Signed(1),
            "Int16" => Scalar::Signed(2),
            "Int32" => Scalar::Signed(4),
            "Int64" => Scalar::Signed(8),
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::Float(s) | Scalar::Unsigned(s) | Scalar::Signed(s) => s,
        }
    }

    /// Decodes `bytes` (a whole number of values) in the given byte order.
    fn decode(self, bytes: &[u8], little: bool) -> Numbers {
        let size = self.size();
        let word = |chunk: &[u8]| -> [u8; 8] {
            let mut w = [0u8; 8];
            if little {
                w[..size].copy_from_slice(chunk);
            } else {
                for (k, b) in chunk.iter().rev().enumerate() {
                    w[k] = *b;
                }
            }
            w
        };
        let chunks = bytes.chunks_exact(size);
        match self {
            Scalar::Float(4) => Numbers::Float(
                chunks
                    .map(|c| {
                        let w = word(c);
                        f64::from(f32::from_le_bytes([w[0], w[1], w[2], w[3]]))
                    })
                    .collect(),
            ),
            Scalar::Float(_) => {
                Numbers::Float(chunks.map(|c| f64::from_le_bytes(word(c))).collect())
            }
            Scalar::Unsigned(_) => {
                Numbers::Unsigned(chunks.map(|c| u64::from_le_bytes(word(c))).collect())
            }
            Scalar::Signed(_) => {
                // sign-extend from `size` bytes
                let shift = 64 - 8 * size as u32;
                Numbers::Signed(
                    chunks
                        .map(|c| (i64::from_le_bytes(word(c)) << shift) >> shift)
                        .collect(),
                )
            }
        }
    }

    /// Parses whitespace-separated values of an `ascii` array.
    fn parse_ascii(self, text: &str) -> Result<Numbers, String> {
        let bad = |t: &str| format!("`{t}` is not a number of the array's type");
        let words = text.split_ascii_whitespace();
        Ok(match self {
            Scalar::Float(_) => Numbers::Float(
                words
                    .map(|t| t.parse::<f64>().map_err(|_| bad(t)))
                    .collect::<Result<_, _>>()?,
            ),
            Scalar::Unsigned(_) => Numbers::Unsigned(
                words
                    .map(|t| t.parse::<u64>().map_err(|_| bad(t)))
                    .collect::<Result<_, _>>()?,
            ),
            Scalar::Signed(_) => Numbers::Signed(
                words
                    .map(|t| t.parse::<i64>().map_err(|_| bad(t)))
                    .collect::<Result<_, _>>()?,
            ),
        })
    }
}

/// What the file header says about the binary arrays.
struct Encoding {
    little: bool,
    /// Bytes of the byte-count header of a binary array (4: UInt32, 8: UInt64).
    header: usize,
}

/// The attributes of a start tag, names and values as text (entities replaced).
fn attributes(tag: &BytesStart<'_>) -> Result<Vec<(String, String)>, ParseError> {
    let mut out = Vec::new();
    for a in tag.attributes() {
        let a = a.map_err(|e| ParseError::Xml(e.to_string()))?;
        let key = String::from_utf8_lossy(a.key.as_ref()).into_owned();
        let value = xml_unescape(&String::from_utf8_lossy(&a.value));
        out.push((key, value));
    }
    Ok(out)
}

fn attribute<'a>(attrs: &'a [(String, String)], key: &str) -> Option<&'a str> {
    attrs
        .iter()
        .find(|(k, _)| k == key)
        .map(|(_, v)| v.as_str())
}

/// Decodes the text of a `DataArray` with attributes `attrs`.
fn decode_array(
    attrs: &[(String, String)],
    text: &str,
    encoding: &Encoding,
) -> Result<Numbers, String> {
    let name = attribute(attrs, "Name").unwrap_or("points");
    let scalar = attribute(attrs, "type")
        .and_then(Scalar::parse)
        .ok_or_else(|| format!("array `{name}` has no VTK number type"))?;
    match attribute(attrs, "format").unwrap_or("ascii") {
        "ascii" => scalar
            .parse_ascii(text)
            .map_err(|e| format!("array `{name}`: {e}")),
        "binary" => {
            let b64: String = text.chars().filter(|c| !c.is_ascii_whitespace()).collect();
            let bytes = base64_block(&b64, encoding.header)
                .ok_or_else(|| format!("array `{name}` is not valid base64"))?;
            let (head, data) = bytes
                .split_at_checked(encoding.header)
                .ok_or_else(|| format!("array `{name}` is shorter than its header"))?;
            let mut count = [0u8; 8];
            if encoding.little {
                count[..head.len()].copy_from_slice(head);
            } else {
                for (k, b) in head.iter().rev().enumerate() {
                    count[k] = *b;
                }
            }
            let count = u64::from_le_bytes(count);
            if count != data.len() as u64 || data.len() % scalar.size() != 0 {
                return Err(format!(
                    "array `{name}` holds {} bytes, its header says {count}",
                    data.len()
                ));
            }
            Ok(scalar.decode(data, encoding.little))
        }
        other => Err(format!(
            "array `{name}` is in format `{other}`; only inline binary and ascii arrays are read"
        )),
    }
}

/// Decodes a binary array's base64: the header and the data as one block, or as two
/// (the header padded on its own, as some writers do).
fn base64_block(b64: &str, header: usize) -> Option<Vec<u8>> {
    if let Ok(bytes) = BASE64.decode(b64) {
        return Some(bytes);
    }
    let split = header.div_ceil(3) * 4;
    let (head, data) = (b64.get(..split)?, b64.get(split..)?);
    let mut bytes = BASE64.decode(head).ok()?;
    bytes.extend(BASE64.decode(data).ok()?);
    Some(bytes)
}

/// The arrays of one `Piece` read so far.
#[derive(Default)]
struct PieceArrays {
    points: Option<Numbers>,
    point_data: Vec<(String, Numbers)>,
}

/// Parses a `.vtu` text into grains, piece by piece.
fn parse_vtu(text: &str) -> Result<Grains, ParseError> {
    let xml = |e: quick_xml::Error| ParseError::Xml(e.to_string());
    let content = |m: &str| ParseError::Content(m.to_string());
    let mut reader = quick_xml::Reader::from_str(text);
    let mut encoding = None;
    let mut path: Vec<String> = Vec::new();
    let mut piece: Option<PieceArrays> = None;
    // the open DataArray: its attributes and text so far
    let mut array: Option<(Vec<(String, String)>, String)> = None;
    let mut grains = Grains::new();
    loop {
        let event = reader.read_event().map_err(xml)?;
        let (tag, empty) = match &event {
            Event::Start(t) => (Some(t), false),
            Event::Empty(t) => (Some(t), true),
            _ => (None, false),
        };
        if let Some(tag) = tag {
            let name = String::from_utf8_lossy(tag.name().as_ref()).into_owned();
            let attrs = attributes(tag)?;
            match name.as_str() {
                "VTKFile" => {
                    if attribute(&attrs, "type") != Some("UnstructuredGrid") {
                        return Err(content("not an UnstructuredGrid"));
                    }
                    if attribute(&attrs, "compressor").is_some_and(|c| !c.is_empty()) {
                        return Err(content("compressed VTK files are not read"));
                    }
                    encoding = Some(Encoding {
                        little: attribute(&attrs, "byte_order") != Some("BigEndian"),
                        header: match attribute(&attrs, "header_type") {
                            None | Some("UInt32") => 4,
                            Some("UInt64") => 8,
                            Some(other) => {
                                return Err(ParseError::Content(format!(
                                    "header_type `{other}` is not UInt32 or UInt64"
                                )));
                            }
                        },
                    });
                }
                "Piece" if path.last().is_some_and(|p| p == "UnstructuredGrid") => {
                    piece = Some(PieceArrays::default());
                }
                "DataArray" => array = Some((attrs, String::new())),
                "AppendedData" => return Err(content("appended data is not read")),
                _ => {}
            }
            if !empty {
                path.push(name);
                continue;
            }
        }
        match &event {
            Event::Text(t) => {
                if let Some((_, text)) = &mut array {
                    text.push_str(&String::from_utf8_lossy(t));
                }
            }
            Event::CData(t) => {
                if let Some((_, text)) = &mut array {
                    text.push_str(&String::from_utf8_lossy(t));
                }
            }
            Event::Eof => break,
            _ => {}
        }
        // an end tag, or an empty element's end
        let closed = match &event {
            Event::End(_) => path.pop(),
            Event::Empty(t) => Some(String::from_utf8_lossy(t.name().as_ref()).into_owned()),
            _ => None,
        };
        match closed.as_deref() {
            Some("DataArray") => {
                let (attrs, text) = array.take().unwrap_or_default();
                let Some(piece) = piece.as_mut() else {
                    continue;
                };
                let encoding = encoding
                    .as_ref()
                    .ok_or_else(|| content("a DataArray outside a VTKFile"))?;
                match path.last().map(String::as_str) {
                    Some("Points") => {
                        piece.points = Some(
                            decode_array(&attrs, &text, encoding).map_err(ParseError::Content)?,
                        );
                    }
                    Some("PointData") => {
                        let numbers =
                            decode_array(&attrs, &text, encoding).map_err(ParseError::Content)?;
                        let name = attribute(&attrs, "Name").unwrap_or_default().to_string();
                        piece.point_data.push((name, numbers));
                    }
                    _ => {}
                }
            }
            Some("Piece") => {
                if let Some(p) = piece.take() {
                    append_piece(&mut grains, p).map_err(ParseError::Content)?;
                }
            }
            _ => {}
        }
    }
    if encoding.is_none() {
        return Err(ParseError::Xml("no VTKFile element".into()));
    }
    if !path.is_empty() {
        return Err(ParseError::Xml(format!(
            "`{}` is not closed",
            path.join("/")
        )));
    }
    Ok(grains)
}

fn append_piece(grains: &mut Grains, piece: PieceArrays) -> Result<(), String> {
    let points = piece
        .points
        .ok_or_else(|| "a piece has no Points".to_string())?
        .to_f64();
    if points.len() % 3 != 0 {
        return Err(format!(
            "{} point coordinates, not a multiple of 3",
            points.len()
        ));
    }
    let n = points.len() / 3;
    let mut arrays = piece.point_data;
    let mut take = |name: &str| -> Option<Numbers> {
        arrays
            .iter()
            .position(|(k, _)| k == name)
            .map(|i| arrays.swap_remove(i).1)
    };
    let scalars =
        |numbers: Option<Numbers>, name: &str, required: bool| -> Result<Vec<f64>, String> {
            match numbers {
                Some(b) => {
                    if b.len() != n {
                        return Err(format!(
                            "array `{name}` has {} values for {n} points",
                            b.len()
                        ));
                    }
                    Ok(b.to_f64())
                }
                None if required => Err(format!("point data `{name}` is missing")),
                None => Ok(vec![0.0; n]),
            }
        };
    let vectors = |numbers: Option<Numbers>, name: &str| -> Result<Vec<Vec3>, String> {
        match numbers {
            Some(b) => {
                if b.len() != 3 * n {
                    return Err(format!(
                        "array `{name}` has {} values for {n} points × 3",
                        b.len()
                    ));
                }
                Ok(b.to_f64()
                    .chunks_exact(3)
                    .map(|c| Vec3::new(c[0], c[1], c[2]))
                    .collect())
            }
            None => Ok(vec![Vec3::zeros(); n]),
        }
    };
    let ids: Vec<u64> = match take("id") {
        Some(b) => b
            .to_u64()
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
            .to_u64()
            .and_then(|v| v.into_iter().map(|t| u32::try_from(t).ok()).collect())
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

    /// A one-grain file in another writer's style: Float32 points, UInt32 headers,
    /// ascii and binary arrays, a header encoded apart from its data, whitespace.
    #[test]
    fn other_encodings_read() {
        let b64 = |header: &[u8], data: &[u8]| {
            format!("{}{}", BASE64.encode(header), BASE64.encode(data))
        };
        let points: Vec<u8> = [1.5f32, 2.0, -3.25]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        let mass = 2.5f64.to_le_bytes();
        let text = format!(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n\
             <UnstructuredGrid><Piece NumberOfPoints=\"1\" NumberOfCells=\"0\">\n\
             <PointData>\n\
             <DataArray type=\"Int32\" Name=\"id\" format=\"ascii\"> 7 </DataArray>\n\
             <DataArray type=\"Float64\" Name=\"radius\" format=\"ascii\">0.5</DataArray>\n\
             <DataArray type=\"Float64\" Name=\"mass\" format=\"binary\">\n  {}\n</DataArray>\n\
             </PointData>\n\
             <Points><DataArray type=\"Float32\" NumberOfComponents=\"3\" format=\"binary\">{}</DataArray></Points>\n\
             </Piece></UnstructuredGrid></VTKFile>\n",
            b64(&8u32.to_le_bytes(), &mass),
            b64(&12u32.to_le_bytes(), &points),
        );
        let g = read_vtu(text.as_bytes()).unwrap();
        assert_eq!(g.id, [7]);
        assert_eq!(g.grain_type, [1]);
        assert_eq!(g.radius, [0.5]);
        assert_eq!(g.mass, [2.5]);
        assert_eq!(g.position[0], Vec3::new(1.5, 2.0, -3.25));
        // big-endian, UInt64 headers, one block
        let mut be_mass = 8u64.to_be_bytes().to_vec();
        be_mass.extend_from_slice(&(-0.75f64).to_be_bytes());
        let mut be_points = 12u64.to_be_bytes().to_vec();
        for v in [1.5f32, 2.0, -3.25] {
            be_points.extend_from_slice(&v.to_be_bytes());
        }
        let big = text
            .replace("LittleEndian\"", "BigEndian\" header_type=\"UInt64\"")
            .replace(&b64(&8u32.to_le_bytes(), &mass), &BASE64.encode(&be_mass))
            .replace(
                &b64(&12u32.to_le_bytes(), &points),
                &BASE64.encode(&be_points),
            );
        let g = read_vtu(big.as_bytes()).unwrap();
        assert_eq!(g.mass, [-0.75]);
        assert_eq!(g.position[0], Vec3::new(1.5, 2.0, -3.25));
    }

    #[test]
    fn wrong_arrays_are_content_errors() {
        let good = String::from_utf8({
            let mut buf = Vec::new();
            write_vtu(&mut buf, &sample()).unwrap();
            buf
        })
        .unwrap();
        for (from, to, says) in [
            ("Name=\"mass\"", "Name=\"weight\"", "`mass` is missing"),
            (
                "format=\"binary\"",
                "format=\"appended\"",
                "format `appended`",
            ),
            (
                "type=\"UInt64\" Name=\"id\"",
                "type=\"Float64\" Name=\"id\"",
                "non-negative integers",
            ),
            (
                "header_type=\"UInt64\"",
                "header_type=\"UInt32\"",
                "header says",
            ),
            (
                "type=\"UInt32\" Name=\"type\"",
                "type=\"Complex\" Name=\"type\"",
                "no VTK number type",
            ),
        ] {
            let bad = good.replacen(from, to, 1);
            let e = read_vtu(bad.as_bytes()).unwrap_err();
            assert!(matches!(e, VtuError::Content { .. }), "{from}: {e}");
            assert!(e.to_string().contains(says), "{from}: {e}");
        }
        let cut = &good[..good.len() / 2];
        assert!(read_vtu(cut.as_bytes()).is_err());
    }
}
