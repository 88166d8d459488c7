//! Binary little-endian PLY point clouds (frames of the cache), written and read with
//! `ply-rs-bw` (the maintained fork of ply-rs, whose 0.1.3 binary writer is broken).
//!
//! A frame has one `vertex` element with float properties
//! `x y z` (m), `vx vy vz` (m/s), `density` (kg/m^3), `pressure` (Pa), `wx wy wz` (vorticity,
//! 1/s), the uint property `id` (the particle's stable identity, format 2 and later), and header
//! comments `rankine <key> <value>` (frame, time, particle_radius, ...).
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

/// Name of the uint property holding a particle's stable id.
pub const ID_PROPERTY: &str = "id";

/// Marks a particle whose file has no `id`.
pub const NO_ID: u32 = u32::MAX;

/// One particle as a PLY vertex: the values of [`PARTICLE_PROPERTIES`] in order and the id; a
/// property missing from a file being read stays NaN (the id [`NO_ID`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParticleVertex(pub [f32; 11], pub u32);

/// Names of the mesh vertex properties, in file order: position (m), normal, and the vertex
/// attributes (`surface::attributes`): velocity (m/s), speed (m/s), vorticity magnitude (1/s).
/// Blender's PLY importer keeps every property but position, normal, colour and texture
/// coordinates as a float point attribute of the same name.
pub const MESH_PROPERTIES: [&str; 11] = [
    "x",
    "y",
    "z",
    "nx",
    "ny",
    "nz",
    "velocity_x",
    "velocity_y",
    "velocity_z",
    "speed",
    "vorticity",
];

/// Stores a scalar into the slot of `name` among `names` (ignored when not one of them).
fn set_named(values: &mut [f32], names: &[&str], name: &str, value: f32) -> PropertyAccessResult {
    match names.iter().position(|&n| n == name) {
        Some(k) => {
            values[k] = value;
            PropertyAccessResult::Set
        }
        None => PropertyAccessResult::Ignored,
    }
}

/// The scalar in the slot of `name` among `names`.
fn get_named(values: &[f32], names: &[&str], name: &str) -> Option<f32> {
    names.iter().position(|&n| n == name).map(|k| values[k])
}

impl PropertyAccess for ParticleVertex {
    fn new() -> Self {
        Self([f32::NAN; 11], NO_ID)
    }
    fn set_uint(&mut self, name: &str, value: u32) -> PropertyAccessResult {
        if name == ID_PROPERTY {
            self.1 = value;
            PropertyAccessResult::Set
        } else {
            PropertyAccessResult::Ignored
        }
    }
    fn get_uint(&self, name: &str) -> Option<u32> {
        (name == ID_PROPERTY).then_some(self.1)
    }
    fn set_float(&mut self, name: &str, value: f32) -> PropertyAccessResult {
        set_named(&mut self.0, &PARTICLE_PROPERTIES, name, value)
    }
    fn set_double(&mut self, name: &str, value: f64) -> PropertyAccessResult {
        self.set_float(name, value as f32)
    }
    fn get_float(&self, name: &str) -> Option<f32> {
        get_named(&self.0, &PARTICLE_PROPERTIES, name)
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
    /// Whether the file declares the uint property `id`.
    pub has_id: bool,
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

/// Writes `particles` as a binary little-endian PLY with the given header comments, with their
/// ids when `with_id`.
pub fn write_particles<W: Write>(
    out: &mut W,
    comments: &[String],
    particles: &[ParticleVertex],
    with_id: bool,
) -> std::io::Result<()> {
    write_particle_stream(
        out,
        comments,
        particles.len(),
        particles.iter().copied(),
        with_id,
    )
}

/// [`write_particles`] for `count` particles made one at a time by `particles`, so that a frame
/// is written without a copy of it in memory (48 bytes per particle).
pub fn write_particle_stream<W: Write>(
    out: &mut W,
    comments: &[String],
    count: usize,
    particles: impl Iterator<Item = ParticleVertex>,
    with_id: bool,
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
    if with_id {
        vertex.properties.add(PropertyDef::new(
            ID_PROPERTY.to_string(),
            PropertyType::Scalar(ScalarType::UInt),
        ));
    }
    vertex.count = count;
    header.elements.add(vertex.clone());
    let writer = Writer::<ParticleVertex>::new();
    writer.write_header(out, &header)?;
    let mut written = 0;
    for p in particles {
        writer.write_little_endian_element(out, &p, &vertex)?;
        written += 1;
    }
    if written != count {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("{written} particles written where the header declares {count}"),
        ));
    }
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
    let has_id = vertex.properties.contains_key(ID_PROPERTY);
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
        has_id,
    })
}

/// A mesh vertex as a PLY element: the values of [`MESH_PROPERTIES`] (float); a file declares
/// x y z and optionally the normal and the attributes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MeshVertex(pub [f32; 11]);

impl PropertyAccess for MeshVertex {
    fn new() -> Self {
        Self::default()
    }
    fn set_float(&mut self, name: &str, value: f32) -> PropertyAccessResult {
        set_named(&mut self.0, &MESH_PROPERTIES, name, value)
    }
    fn set_double(&mut self, name: &str, value: f64) -> PropertyAccessResult {
        self.set_float(name, value as f32)
    }
    fn get_float(&self, name: &str) -> Option<f32> {
        get_named(&self.0, &MESH_PROPERTIES, name)
    }
}

/// A triangle as a PLY `face` element with `list uchar uint vertex_indices` (what Blender reads).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshFace(pub Vec<u32>);

impl PropertyAccess for MeshFace {
    fn new() -> Self {
        Self::default()
    }
    fn set_list_uint(&mut self, name: &str, value: Vec<u32>) -> PropertyAccessResult {
        if name == "vertex_indices" {
            self.0 = value;
            PropertyAccessResult::Set
        } else {
            PropertyAccessResult::Ignored
        }
    }
    fn set_list_int(&mut self, name: &str, value: Vec<i32>) -> PropertyAccessResult {
        self.set_list_uint(name, value.into_iter().map(|v| v as u32).collect())
    }
    fn get_list_uint(&self, name: &str) -> Option<&[u32]> {
        (name == "vertex_indices").then_some(self.0.as_slice())
    }
}

/// Writes a triangle mesh as binary little-endian PLY: vertex `x y z [nx ny nz]`, face
/// `list uchar uint vertex_indices`, with the given header comments.
pub fn write_mesh<W: Write>(
    out: &mut W,
    comments: &[String],
    mesh: &crate::surface::mesh::SurfaceMesh,
) -> std::io::Result<()> {
    let with_normals = !mesh.normals.is_empty();
    let attributes = mesh.attributes.as_ref();
    let mut header = Header::new();
    header.encoding = Encoding::BinaryLittleEndian;
    header.comments = comments.to_vec();
    let mut vertex = ElementDef::new("vertex".to_string());
    let names = MESH_PROPERTIES
        .iter()
        .enumerate()
        .filter(|&(k, _)| k < 3 || (k < 6 && with_normals) || (k >= 6 && attributes.is_some()));
    for (_, name) in names {
        vertex.properties.add(PropertyDef::new(
            name.to_string(),
            PropertyType::Scalar(ScalarType::Float),
        ));
    }
    vertex.count = mesh.vertices.len();
    let mut face = ElementDef::new("face".to_string());
    face.properties.add(PropertyDef::new(
        "vertex_indices".to_string(),
        PropertyType::List(ScalarType::UChar, ScalarType::UInt),
    ));
    face.count = mesh.triangles.len();
    header.elements.add(vertex.clone());
    header.elements.add(face.clone());
    Writer::<MeshVertex>::new().write_header(out, &header)?;
    // The body by hand: ply-rs-bw's payload writer looks every property up by name and takes
    // each face as a vector of its own, which was a tenth of meshing a 22,500-particle frame
    // (40 of 410 ms). Binary little-endian PLY is a fixed layout: per vertex the declared float
    // properties in order, per face the count 3 (uchar) and three uint indices; the bytes are
    // the ones ply-rs-bw wrote.
    let per_vertex =
        3 + if with_normals { 3 } else { 0 } + if attributes.is_some() { 5 } else { 0 };
    let mut body =
        Vec::with_capacity(mesh.vertices.len() * per_vertex * 4 + mesh.triangles.len() * 13);
    for (i, p) in mesh.vertices.iter().enumerate() {
        let mut put = |v: f32| body.extend_from_slice(&v.to_le_bytes());
        p.iter().for_each(|&c| put(c));
        if with_normals {
            mesh.normals[i].iter().for_each(|&c| put(c));
        }
        if let Some(a) = attributes {
            a.velocity[i].iter().for_each(|&c| put(c));
            put(a.speed[i]);
            put(a.vorticity[i]);
        }
    }
    for t in &mesh.triangles {
        body.push(3);
        t.iter()
            .for_each(|&k| body.extend_from_slice(&k.to_le_bytes()));
    }
    out.write_all(&body)
}

/// Reads a triangle mesh PLY (vertex x y z [nx ny nz] [velocity_x velocity_y velocity_z speed
/// vorticity], face vertex_indices).
pub fn read_mesh<R: BufRead>(input: R) -> std::io::Result<crate::surface::mesh::SurfaceMesh> {
    let mut reader = Reader::new(input);
    let vp = Parser::<MeshVertex>::new();
    let header = vp.read_header(&mut reader)?;
    let mut mesh = crate::surface::mesh::SurfaceMesh::default();
    for (name, def) in &header.elements {
        match name.as_str() {
            "vertex" => {
                let has_normals = def.properties.contains_key("nx");
                let mut attributes = MESH_PROPERTIES[6..]
                    .iter()
                    .all(|n| def.properties.contains_key(*n))
                    .then(crate::surface::attributes::VertexAttributes::default);
                for v in vp.read_payload_for_element(&mut reader, def, &header)? {
                    mesh.vertices.push([v.0[0], v.0[1], v.0[2]]);
                    if has_normals {
                        mesh.normals.push([v.0[3], v.0[4], v.0[5]]);
                    }
                    if let Some(a) = &mut attributes {
                        a.velocity.push([v.0[6], v.0[7], v.0[8]]);
                        a.speed.push(v.0[9]);
                        a.vorticity.push(v.0[10]);
                    }
                }
                mesh.attributes = attributes;
            }
            "face" => {
                for f in
                    Parser::<MeshFace>::new().read_payload_for_element(&mut reader, def, &header)?
                {
                    if f.0.len() != 3 {
                        return Err(std::io::Error::new(
                            std::io::ErrorKind::InvalidData,
                            "only triangle faces are supported",
                        ));
                    }
                    mesh.triangles.push([f.0[0], f.0[1], f.0[2]]);
                }
            }
            _ => {
                Parser::<ply_rs_bw::ply::DefaultElement>::new().read_payload_for_element(
                    &mut reader,
                    def,
                    &header,
                )?;
            }
        }
    }
    Ok(mesh)
}

/// Names of the whitewater particle properties, in file order: position (m), velocity (m/s),
/// `type` (0 spray, 1 foam, 2 bubble) and remaining `lifetime` (s), all float (Blender's PLY
/// importer keeps each as a float point attribute).
pub const DIFFUSE_PROPERTIES: [&str; 8] = ["x", "y", "z", "vx", "vy", "vz", "type", "lifetime"];

/// A whitewater particle as a PLY vertex: the values of [`DIFFUSE_PROPERTIES`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DiffuseVertex(pub [f32; 8]);

impl PropertyAccess for DiffuseVertex {
    fn new() -> Self {
        Self([f32::NAN; 8])
    }
    fn set_float(&mut self, name: &str, value: f32) -> PropertyAccessResult {
        set_named(&mut self.0, &DIFFUSE_PROPERTIES, name, value)
    }
    fn get_float(&self, name: &str) -> Option<f32> {
        get_named(&self.0, &DIFFUSE_PROPERTIES, name)
    }
}

/// Writes whitewater particles as a binary little-endian PLY with the given header comments.
pub fn write_diffuse<W: Write>(
    out: &mut W,
    comments: &[String],
    particles: &[DiffuseVertex],
) -> std::io::Result<()> {
    let mut header = Header::new();
    header.encoding = Encoding::BinaryLittleEndian;
    header.comments = comments.to_vec();
    let mut vertex = ElementDef::new("vertex".to_string());
    for name in DIFFUSE_PROPERTIES {
        vertex.properties.add(PropertyDef::new(
            name.to_string(),
            PropertyType::Scalar(ScalarType::Float),
        ));
    }
    vertex.count = particles.len();
    header.elements.add(vertex.clone());
    let writer = Writer::<DiffuseVertex>::new();
    writer.write_header(out, &header)?;
    writer.write_payload_of_element(out, &particles.to_vec(), &vertex, &header)?;
    Ok(())
}

/// Reads a whitewater PLY written by [`write_diffuse`]: its particles and header comments.
pub fn read_diffuse<R: BufRead>(input: R) -> std::io::Result<(Vec<DiffuseVertex>, Vec<String>)> {
    let mut reader = Reader::new(input);
    let parser = Parser::<DiffuseVertex>::new();
    let header = parser.read_header(&mut reader)?;
    let vertex = header.elements.get("vertex").ok_or_else(|| {
        std::io::Error::new(std::io::ErrorKind::InvalidData, "no `vertex` element")
    })?;
    if let Some(missing) = DIFFUSE_PROPERTIES
        .iter()
        .find(|n| !vertex.properties.contains_key(**n))
    {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("the vertex element lacks `{missing}`"),
        ));
    }
    let particles = parser.read_payload_for_element(&mut reader, vertex, &header)?;
    Ok((particles, header.comments.clone()))
}
