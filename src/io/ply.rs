//! Binary little-endian PLY point clouds (frames of the cache), written and read with
//! `ply-rs-bw` (the maintained fork of ply-rs, whose 0.1.3 binary writer is broken).
//!
//! A frame has one `vertex` element with float properties
//! `x y z` (m), `vx vy vz` (m/s), `density` (kg/m^3), `pressure` (Pa), `wx wy wz` (vorticity,
//! 1/s), and header comments `rankine <key> <value>` (frame, time, particle_radius, ...).
//! splashsurf, Blender and ParaView read it as is (they take `x y z` and ignore or import the rest).

use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{
    Addable, ElementDef, Encoding, Header, PropertyAccess, PropertyAccessResult, PropertyDef,
    PropertyType, ScalarType,
};
use ply_rs_bw::writer::Writer;
use std::io::{BufRead, Write};

/// Names of the per-particle properties, in file order.
pub const PARTICLE_PROPERTIES: [&str; 11] = [
    "x", "y", "z", "vx", "vy", "vz", "density", "pressure", "wx", "wy", "wz",
];

/// One particle as a PLY vertex: the values of [`PARTICLE_PROPERTIES`] in order; a property
/// missing from a file being read stays NaN.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParticleVertex(pub [f32; 11]);

fn slot(name: &str) -> Option<usize> {
    PARTICLE_PROPERTIES.iter().position(|&p| p == name)
}

impl PropertyAccess for ParticleVertex {
    fn new() -> Self {
        Self([f32::NAN; 11])
    }
    fn set_float(&mut self, name: &str, value: f32) -> PropertyAccessResult {
        match slot(name) {
            Some(k) => {
                self.0[k] = value;
                PropertyAccessResult::Set
            }
            None => PropertyAccessResult::Ignored,
        }
    }
    fn set_double(&mut self, name: &str, value: f64) -> PropertyAccessResult {
        self.set_float(name, value as f32)
    }
    fn get_float(&self, name: &str) -> Option<f32> {
        slot(name).map(|k| self.0[k])
    }
}

/// A particle point cloud read from a PLY file.
#[derive(Clone, Debug, Default)]
pub struct PointCloud {
    /// Particles (missing properties are NaN).
    pub particles: Vec<ParticleVertex>,
    /// Header comments (without the `comment ` keyword).
    pub comments: Vec<String>,
    /// Which of [`PARTICLE_PROPERTIES`] the file declares.
    pub has: [bool; 11],
}

impl PointCloud {
    /// Value of header comment `rankine <key> <value>`.
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.comments.iter().find_map(|c| {
            let mut it = c.split_whitespace();
            (it.next() == Some("rankine") && it.next() == Some(key))
                .then(|| it.next())
                .flatten()
        })
    }

    /// Positions (m).
    pub fn positions(&self) -> Vec<[f32; 3]> {
        self.particles
            .iter()
            .map(|p| [p.0[0], p.0[1], p.0[2]])
            .collect()
    }
}

/// Writes `particles` as a binary little-endian PLY with the given header comments.
pub fn write_particles<W: Write>(
    out: &mut W,
    comments: &[String],
    particles: &[ParticleVertex],
) -> std::io::Result<()> {
    let mut header = Header::new();
    header.encoding = Encoding::BinaryLittleEndian;
    header.comments = comments.to_vec();
    let mut vertex = ElementDef::new("vertex".to_string());
    for name in PARTICLE_PROPERTIES {
        vertex.properties.add(PropertyDef::new(
            name.to_string(),
            PropertyType::Scalar(ScalarType::Float),
        ));
    }
    vertex.count = particles.len();
    header.elements.add(vertex.clone());
    let writer = Writer::<ParticleVertex>::new();
    writer.write_header(out, &header)?;
    // The writer takes a `&Vec`; frames are built as a Vec anyway.
    writer.write_payload_of_element(out, &particles.to_vec(), &vertex, &header)?;
    Ok(())
}

/// Reads a PLY point cloud (ASCII or binary; float or double `x y z` and optional particle
/// properties). Other elements and properties are ignored.
pub fn read_particles<R: BufRead>(input: R) -> std::io::Result<PointCloud> {
    let mut reader = Reader::new(input);
    let parser = Parser::<ParticleVertex>::new();
    let header = parser.read_header(&mut reader)?;
    let vertex = header.elements.get("vertex").ok_or_else(|| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "the PLY file has no `vertex` element",
        )
    })?;
    let mut has = [false; 11];
    for (k, name) in PARTICLE_PROPERTIES.iter().enumerate() {
        has[k] = vertex.properties.contains_key(*name);
    }
    if !(has[0] && has[1] && has[2]) {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "the PLY vertex element lacks x, y or z",
        ));
    }
    let mut particles = Vec::new();
    for (name, def) in &header.elements {
        if name == "vertex" {
            particles = parser.read_payload_for_element(&mut reader, def, &header)?;
        } else {
            // Elements before or after the vertices are parsed and dropped.
            Parser::<ply_rs_bw::ply::DefaultElement>::new().read_payload_for_element(
                &mut reader,
                def,
                &header,
            )?;
        }
    }
    Ok(PointCloud {
        particles,
        comments: header.comments.clone(),
        has,
    })
}
