//! Surface reconstruction accuracy: a ball of particles, resting water, a thin sheet, droplets,
//! and the mesh writers against independent readers.

use rankine::surface::mesh::SurfaceMesh;
use rankine::surface::{reconstruct, SurfaceParams};

/// Deterministic xorshift in [-1, 1).
fn rng(seed: u64) -> impl FnMut() -> f32 {
    let mut s = seed;
    move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        ((s >> 11) as f64 / (1u64 << 52) as f64 - 1.0) as f32
    }
}

/// Lattice sites of spacing `d` inside `keep`, jittered by up to `jitter * d`.
fn lattice(
    lo: [f32; 3],
    hi: [f32; 3],
    d: f32,
    jitter: f32,
    keep: impl Fn([f32; 3]) -> bool,
) -> Vec<[f32; 3]> {
    let mut r = rng(42);
    let n = [0, 1, 2].map(|k| ((hi[k] - lo[k]) / d).round() as i32);
    let mut out = Vec::new();
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let p = [
                    lo[0] + (i as f32 + 0.5) * d,
                    lo[1] + (j as f32 + 0.5) * d,
                    lo[2] + (k as f32 + 0.5) * d,
                ];
                if keep(p) {
                    out.push([
                        p[0] + jitter * d * r(),
                        p[1] + jitter * d * r(),
                        p[2] + jitter * d * r(),
                    ]);
                }
            }
        }
    }
    out
}

/// Least-squares sphere through the vertices: (centre, radius, rms and max distance).
fn sphere_fit(m: &SurfaceMesh) -> ([f64; 3], f64, f64, f64) {
    let n = m.vertices.len() as f64;
    let c = [0, 1, 2].map(|k| m.vertices.iter().map(|v| v[k] as f64).sum::<f64>() / n);
    let d: Vec<f64> = m
        .vertices
        .iter()
        .map(|v| {
            (0..3)
                .map(|k| (v[k] as f64 - c[k]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    let r = d.iter().sum::<f64>() / n;
    let rms = (d.iter().map(|x| (x - r).powi(2)).sum::<f64>() / n).sqrt();
    let max = d.iter().map(|x| (x - r).abs()).fold(0.0, f64::max);
    (c, r, rms, max)
}

fn euler(m: &SurfaceMesh) -> i64 {
    let mut edges = std::collections::HashSet::new();
    for t in &m.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            edges.insert((a.min(b), a.max(b)));
        }
    }
    m.vertices.len() as i64 - edges.len() as i64 + m.triangles.len() as i64
}

/// A jittered ball of particles: the mesh is closed, manifold and oriented, encloses the
/// particles' volume N (2r)^3 within 2 % (the issue's bound), and is round.
#[test]
fn ball_is_closed_round_and_holds_its_volume() {
    let r = 0.01f32;
    let d = 2.0 * r;
    let radius = 0.2f32;
    let pts = lattice([-radius; 3], [radius; 3], d, 0.1, |p| {
        p.iter().map(|c| c * c).sum::<f32>() <= radius * radius
    });
    let volume = pts.len() as f64 * (d as f64).powi(3);
    let mut rounds = Vec::new();
    for anisotropic in [true, false] {
        let p = SurfaceParams {
            particle_radius: r as f64,
            anisotropic,
            ..Default::default()
        };
        let (mesh, _) = reconstruct(&pts, &p);
        let rep = mesh.check();
        let (_, fit_r, rms, max) = sphere_fit(&mesh);
        println!(
            "ball ({}): {} particles, {} triangles, {:?}, volume {:+.2} %, fit radius {:.4} m, rms {:.3} r, max {:.3} r",
            if anisotropic { "anisotropic" } else { "isotropic" },
            pts.len(),
            mesh.triangles.len(),
            rep,
            100.0 * (rep.volume / volume - 1.0),
            fit_r,
            rms / r as f64,
            max / r as f64
        );
        assert!(rep.is_watertight(), "{rep:?}");
        assert_eq!(rep.components, 1);
        assert_eq!(euler(&mesh), 2, "a ball is a topological sphere");
        assert!(
            (rep.volume / volume - 1.0).abs() < 0.02,
            "volume off by {:.2} %",
            100.0 * (rep.volume / volume - 1.0)
        );
        // Outward normals: every vertex normal points away from the centre.
        let out = mesh
            .vertices
            .iter()
            .zip(&mesh.normals)
            .filter(|(v, n)| v[0] * n[0] + v[1] * n[1] + v[2] * n[2] > 0.0)
            .count();
        assert_eq!(out, mesh.vertices.len(), "inward vertex normals");
        rounds.push((rms, max));
    }
    // Vertex distance to the fitted sphere, in particle radii: the anisotropic mesh reaches rms
    // 0.14 r with 10 % jitter (isotropic: 0.31 r); the bound 0.2 r leaves room for the jitter
    // pattern, and anisotropic must be at least as round as isotropic.
    let (aniso, iso) = (rounds[0], rounds[1]);
    assert!(
        aniso.0 < 0.2 * r as f64,
        "anisotropic ball rms {} m",
        aniso.0
    );
    assert!(
        aniso.0 <= iso.0,
        "anisotropic rms {} vs isotropic {}",
        aniso.0,
        iso.0
    );
}

/// Resting water in a box (a jittered lattice block): the top surface of the anisotropic mesh is
/// flat, and visibly flatter than the isotropic one.
#[test]
fn resting_water_has_a_flat_top() {
    let r = 0.01f32;
    let pts = lattice([0.0; 3], [0.4, 0.4, 0.2], 2.0 * r, 0.05, |_| true);
    let mut deviation = Vec::new();
    for anisotropic in [true, false] {
        let p = SurfaceParams {
            particle_radius: r as f64,
            anisotropic,
            ..Default::default()
        };
        let (mesh, _) = reconstruct(&pts, &p);
        assert!(mesh.check().is_watertight());
        // Vertices of the top face away from the edges (more than 3 diameters in).
        let (mut sum, mut n) = (0.0f64, 0usize);
        for (v, nrm) in mesh.vertices.iter().zip(&mesh.normals) {
            if v[2] > 0.15 && v[0] > 0.06 && v[0] < 0.34 && v[1] > 0.06 && v[1] < 0.34 {
                let angle = (nrm[2] as f64).clamp(-1.0, 1.0).acos().to_degrees();
                sum += angle * angle;
                n += 1;
            }
        }
        let rms = (sum / n as f64).sqrt();
        println!(
            "resting water ({}): {n} top vertices, rms normal deviation from vertical {rms:.2} deg",
            if anisotropic {
                "anisotropic"
            } else {
                "isotropic"
            }
        );
        assert!(n > 500);
        deviation.push(rms);
    }
    // "A few degrees" (issue) for anisotropic kernels; isotropic must be bumpier.
    assert!(
        deviation[0] < 5.0,
        "anisotropic top rms {:.2} deg",
        deviation[0]
    );
    assert!(
        deviation[1] > deviation[0],
        "isotropic {:.2} deg vs anisotropic {:.2} deg",
        deviation[1],
        deviation[0]
    );
}

/// A sheet one particle thick stays a closed sheet without holes (a topological sphere), and
/// isolated droplets become small closed blobs, one each.
#[test]
fn thin_sheet_has_no_holes_and_droplets_stay_blobs() {
    let r = 0.01f32;
    let mut pts = lattice([0.0, 0.0, 0.0], [0.4, 0.4, 2.0 * r], 2.0 * r, 0.05, |_| {
        true
    });
    let sheet = pts.len();
    for k in 0..5 {
        pts.push([0.1 + 0.05 * k as f32, 0.2, 0.3]);
    }
    let (mesh, _) = reconstruct(
        &pts,
        &SurfaceParams {
            particle_radius: r as f64,
            ..Default::default()
        },
    );
    let rep = mesh.check();
    println!(
        "sheet of {sheet} particles + 5 droplets: {rep:?}, euler characteristic {}",
        euler(&mesh)
    );
    assert!(rep.is_watertight(), "{rep:?}");
    assert_eq!(rep.components, 6, "one sheet and five droplets");
    // Closed components are spheres (characteristic 2 each); a hole in the sheet would lower it.
    assert_eq!(euler(&mesh), 12, "holes in the sheet or droplets");
    let droplet_vertices = mesh.vertices.iter().filter(|v| v[2] > 0.2).count();
    assert!(droplet_vertices > 20, "droplets vanished");
    assert!(
        mesh.vertices
            .iter()
            .filter(|v| v[2] > 0.2)
            .all(|v| (v[2] - 0.3).abs() < 2.0 * r),
        "droplets must stay small"
    );
}

/// PLY and OBJ meshes read back through independent readers (ply-rs-bw's parser, tobj) exactly.
#[test]
fn mesh_writers_round_trip_through_independent_readers() {
    let pts = lattice([-0.1; 3], [0.1; 3], 0.02, 0.1, |p| {
        p.iter().map(|c| c * c).sum::<f32>() < 0.01
    });
    let (mesh, _) = reconstruct(&pts, &SurfaceParams::default());
    assert!(!mesh.triangles.is_empty());
    let mut ply = Vec::new();
    rankine::io::ply::write_mesh(&mut ply, &["rankine frame 3".into()], &mesh).unwrap();
    let back = rankine::io::ply::read_mesh(std::io::Cursor::new(&ply)).unwrap();
    assert_eq!(back, mesh, "PLY round trip");
    assert!(
        String::from_utf8_lossy(&ply[..400]).contains("property list uchar uint vertex_indices")
    );

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.obj");
    let mut f = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
    rankine::io::obj::write_mesh(&mut f, &["rankine frame 3".into()], &mesh).unwrap();
    drop(f);
    let (models, _) = tobj::load_obj(
        &path,
        &tobj::LoadOptions {
            single_index: true,
            triangulate: false,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(models.len(), 1);
    let m = &models[0].mesh;
    assert_eq!(m.positions.len(), 3 * mesh.vertices.len());
    assert_eq!(m.indices.len(), 3 * mesh.triangles.len());
    for (i, t) in mesh.triangles.iter().enumerate() {
        for (k, &corner) in t.iter().enumerate() {
            let (ours, theirs) = (corner as usize, m.indices[3 * i + k] as usize);
            for c in 0..3 {
                assert_eq!(
                    mesh.vertices[ours][c],
                    m.positions[3 * theirs + c],
                    "position of triangle {i} corner {k}"
                );
                assert_eq!(
                    mesh.normals[ours][c],
                    m.normals[3 * theirs + c],
                    "normal of triangle {i} corner {k}"
                );
            }
        }
    }
}

/// Vertex attributes: a rigidly translating block gives its own velocity at every vertex (the
/// weights are normalised, so a uniform field is reproduced to rounding: 1e-5 m/s on 2 m/s,
/// f32), speed is its length, and a vorticity that grows with height reaches the top surface
/// larger than the bottom; the attributes survive the PLY writer and reader.
#[test]
fn vertex_attributes_carry_the_particle_velocity_and_vorticity() {
    use rankine::surface::attributes::ParticleFields;
    let pts = lattice([0.0; 3], [0.2, 0.2, 0.2], 0.02, 0.2, |_| true);
    let u = [1.5f32, -1.0, 0.5];
    let fields = ParticleFields {
        velocity: vec![u; pts.len()],
        vorticity: pts.iter().map(|p| 10.0 * p[2]).collect(),
    };
    let p = SurfaceParams::default();
    let (mesh, _) = rankine::surface::reconstruct_within(&pts, Some(&fields), &p, None).unwrap();
    let a = mesh.attributes.as_ref().expect("attributes were asked for");
    assert_eq!(a.velocity.len(), mesh.vertices.len());
    let speed = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
    for (k, v) in a.velocity.iter().enumerate() {
        for c in 0..3 {
            assert!((v[c] - u[c]).abs() < 1e-5, "vertex {k}: {v:?}");
        }
        assert!((a.speed[k] - speed).abs() < 1e-5);
    }
    let mean = |top: bool| {
        let sel: Vec<f32> = (0..mesh.vertices.len())
            .filter(|&k| (mesh.vertices[k][2] > 0.15) == top && (mesh.vertices[k][2] < 0.05) != top)
            .map(|k| a.vorticity[k])
            .collect();
        sel.iter().sum::<f32>() / sel.len() as f32
    };
    let (top, bottom) = (mean(true), mean(false));
    assert!(top > 1.5 && bottom < 0.5, "top {top}, bottom {bottom}");
    // Without the switch, or without fields, no attributes.
    let off = SurfaceParams {
        attributes: false,
        ..SurfaceParams::default()
    };
    let (plain, _) = rankine::surface::reconstruct_within(&pts, Some(&fields), &off, None).unwrap();
    assert!(plain.attributes.is_none());
    assert_eq!(plain.vertices, mesh.vertices);
    // PLY round trip.
    let mut bytes = Vec::new();
    rankine::io::ply::write_mesh(&mut bytes, &[], &mesh).unwrap();
    let back = rankine::io::ply::read_mesh(std::io::Cursor::new(bytes)).unwrap();
    assert_eq!(back.attributes.as_ref(), Some(a));
}
