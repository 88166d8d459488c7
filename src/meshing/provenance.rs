//! What a mesh file records about how it was made, so that a rerun remeshes exactly the frames
//! whose source frame or settings changed.
//!
//! Every mesh carries two header comments (PLY `comment`, OBJ `#` lines), written atomically with
//! the mesh itself:
//!
//! ```text
//! rankine source crc32:1a2b3c4d bytes:1170153    the particle frame it was made from
//! rankine settings crc32:5e6f7a8b                the resolved surface settings and format
//! rankine input ../cache                         the input, relative to the mesh folder
//! ```
//!
//! The input line tells the meshes of one simulation from another's: meshing cache B into a
//! folder of cache A's meshes would otherwise replace A's meshes as stale and delete the rest as
//! orphans. It is the input's path relative to the mesh folder (for a pattern, its folder's path
//! and the pattern's file name), so that a shot folder moved or copied as a whole keeps its
//! meshes' inputs. Meshes written before the line existed have none and count as this input's.
//!
//! The record lives in the mesh rather than in a shared manifest file so that farm tasks meshing
//! disjoint frame ranges of one folder never race on it, and a mesh and its record can never
//! disagree (they are one atomic file).

use super::Format;
use crate::surface::SurfaceParams;
use std::io::Read;
use std::path::Path;

/// How an existing mesh file relates to its source frame and the settings of this run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshState {
    /// No mesh file.
    Missing,
    /// Made by rankine from this source frame with these settings.
    Current,
    /// Made by rankine, but from another source frame, with other settings, or by a version
    /// that kept no record: remeshed.
    Stale,
    /// A file rankine did not write: never replaced without `--force`.
    Foreign,
}

/// The record comments of a mesh made from a source frame with fingerprint `source` under
/// `settings`, of the input `input` ([`source_fingerprint`], [`settings_fingerprint`],
/// [`input_record`]).
pub fn record_comments(source: &str, settings: &str, input: &str) -> [String; 3] {
    [
        format!("rankine source {source}"),
        format!("rankine settings {settings}"),
        format!("rankine input {input}"),
    ]
}

/// The input line's value for meshes in the folder `output` made from `input` (a cache folder,
/// or a pattern's folder joined with its file name): the input's canonical path relative to the
/// output's, with `/` separators. Both must exist.
pub fn input_record(output: &Path, input: &Path) -> std::io::Result<String> {
    let (output, input) = (output.canonicalize()?, input.canonicalize()?);
    let relative = pathdiff::diff_paths(&input, &output).unwrap_or(input);
    let parts: Vec<String> = relative
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    // One header line: a control character in a folder name (a newline) would end it early.
    let text: String = parts
        .join("/")
        .chars()
        .map(|c| if c.is_control() { '?' } else { c })
        .collect();
    Ok(if text.is_empty() { ".".into() } else { text })
}

/// The input a rankine mesh records (`None` for a file that is not a rankine mesh or a mesh
/// written before meshes recorded their input).
pub fn recorded_input(path: &Path) -> Option<String> {
    read_record(path).and_then(|r| r.input)
}

/// `crc32:XXXXXXXX bytes:N` of the file at `path`.
pub fn source_fingerprint(path: &Path) -> std::io::Result<String> {
    let bytes = std::fs::read(path)?;
    Ok(format!(
        "crc32:{:08x} bytes:{}",
        crc32fast::hash(&bytes),
        bytes.len()
    ))
}

/// `crc32:XXXXXXXX` of the resolved surface settings, the format and rankine's version (a new
/// version may mesh differently, so its meshes count as stale).
pub fn settings_fingerprint(format: Format, params: &SurfaceParams) -> String {
    let text = format!("{} {format:?} {params:?}", env!("CARGO_PKG_VERSION"));
    format!("crc32:{:08x}", crc32fast::hash(text.as_bytes()))
}

/// The state of the mesh at `mesh` for a source frame with fingerprint `source` under
/// `settings` (`None`: settings not checked, as `farm status` does, which knows only the
/// cache).
pub fn mesh_state(mesh: &Path, source: &str, settings: Option<&str>) -> MeshState {
    if !mesh.exists() {
        return MeshState::Missing;
    }
    let Some(record) = read_record(mesh) else {
        return MeshState::Foreign;
    };
    let matches = record.source.as_deref() == Some(source)
        && settings.is_none_or(|s| record.settings.as_deref() == Some(s));
    if matches {
        MeshState::Current
    } else {
        MeshState::Stale
    }
}

/// The frame number of a mesh file name `fluid_NNNN.ply|obj`.
pub fn mesh_frame(name: &str) -> Option<u64> {
    name.strip_prefix("fluid_")
        .and_then(|s| s.strip_suffix(".ply").or_else(|| s.strip_suffix(".obj")))
        .and_then(|n| n.parse().ok())
}

/// True when the file at `path` is a mesh rankine wrote.
pub fn is_rankine_mesh(path: &Path) -> bool {
    read_record(path).is_some()
}

/// What a rankine mesh header records (`None` when the file is not a rankine mesh).
#[derive(Debug, Default)]
struct Record {
    source: Option<String>,
    settings: Option<String>,
    input: Option<String>,
}

/// The record in the header of the mesh at `path`: PLY `comment rankine ...` lines before
/// `end_header`, or the leading `# rankine ...` lines of an OBJ file.
fn read_record(path: &Path) -> Option<Record> {
    let mut head = Vec::with_capacity(4096);
    std::fs::File::open(path)
        .ok()?
        .take(4096)
        .read_to_end(&mut head)
        .ok()?;
    let text = String::from_utf8_lossy(&head);
    let (prefix, header): (&str, Vec<&str>) = if text.starts_with("ply\n") {
        let lines = text.lines().take_while(|l| *l != "end_header");
        ("comment rankine ", lines.collect())
    } else {
        (
            "# rankine ",
            text.lines().take_while(|l| l.starts_with('#')).collect(),
        )
    };
    let mut record = Record::default();
    let mut ours = false;
    for rest in header.iter().filter_map(|l| l.strip_prefix(prefix)) {
        ours = true;
        if let Some(v) = rest.strip_prefix("source ") {
            record.source = Some(v.to_string());
        } else if let Some(v) = rest.strip_prefix("settings ") {
            record.settings = Some(v.to_string());
        } else if let Some(v) = rest.strip_prefix("input ") {
            record.input = Some(v.to_string());
        }
    }
    ours.then_some(record)
}
