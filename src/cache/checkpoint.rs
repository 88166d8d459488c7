//! The resume checkpoint: the complete persistent [`WorldState`] after an output frame, so that a
//! killed run restarted with `--resume` continues bit for bit.
//!
//! Format (little endian): magic `RNKCKPT7`, u32 bytes per real (4 or 8), u32 scene fingerprint
//! (CRC-32 of the scene as run, end time left out: [`crate::simulate::scene_fingerprint`]),
//! u64 frame, f64 time,
//! u64 steps, u64 removed, u64 sunk, u64 emitted, u64 leak corrections, u64 nozzle count k and
//! k f64 jet advances, u64 free-solid count f and 13 f64 per free solid (centre of mass,
//! orientation quaternion xyzw, velocity, angular velocity), 7 f64 guards (domain min, max,
//! speed limit), u8 has_omega_prev, u64 particle count n, then x (3n reals), v (3n),
//! p (n), omega_prev (3n), spin (3n), u32 next particle id, n u32 particle ids, psi (3n), pending
//! (3n), and a CRC-32 of everything before it. A torn or foreign file is rejected, never
//! half-loaded. Version 6 files (no pending: written before `turbulence.interval` existed, when
//! every step gave back its own loss) load with pending = 0; version 5
//! files (no psi: they were written before the refinement's potential induction existed) load
//! with psi = 0 too; version 4 files (no ids, no psi) and version 3 files (no ids, no psi, no scene
//! fingerprint) still load, and their particles get the ids 0..n in stored order. (Solid poses
//! are not stored: they are functions of time.)

use crate::sim::particles::Fluid;
use crate::sim::WorldState;
use crate::{Real, Vec3};
use std::io::{self, Write};

const MAGIC: &[u8; 8] = b"RNKCKPT7";
/// Version 6: the same without pending.
const MAGIC_V6: &[u8; 8] = b"RNKCKPT6";
/// Version 5: the same as version 6 without psi.
const MAGIC_V5: &[u8; 8] = b"RNKCKPT5";
/// Version 4: the same as version 5 without the particle ids.
const MAGIC_V4: &[u8; 8] = b"RNKCKPT4";
/// Version 3: the same as version 4 without the scene fingerprint.
const MAGIC_V3: &[u8; 8] = b"RNKCKPT3";

/// A checkpoint as stored on disk.
#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint {
    /// Fingerprint of the scene that wrote it (`None` in version 3 files).
    pub scene: Option<u32>,
    /// Last output frame contained in the cache.
    pub frame: u64,
    /// State right after that frame.
    pub state: WorldState,
}

/// Why a checkpoint could not be decoded.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    /// Not a rankine checkpoint, or from another build precision.
    #[error("{0}")]
    Format(String),
    /// Cut short or corrupted.
    #[error("the checkpoint is truncated or corrupted ({0})")]
    Corrupt(String),
}

/// Passes bytes on to `inner` and keeps their CRC-32 (crc32fast hashes incrementally; the
/// adapter lets the checkpoint stream to its file instead of being built in memory first).
struct CrcWriter<W> {
    inner: W,
    hasher: crc32fast::Hasher,
}

impl<W: Write> Write for CrcWriter<W> {
    fn write(&mut self, bytes: &[u8]) -> io::Result<usize> {
        let n = self.inner.write(bytes)?;
        self.hasher.update(&bytes[..n]);
        Ok(n)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

fn put_vecs(out: &mut impl Write, v: &[Vec3]) -> io::Result<()> {
    for p in v {
        for c in p.to_array() {
            out.write_all(&c.to_le_bytes())?;
        }
    }
    Ok(())
}

/// Writes the checkpoint of `state` after output frame `frame`, for the scene with fingerprint
/// `scene`, to `out` in the format above, without a copy of the state or of the bytes in memory
/// (at a million particles they were 150 MB on top of the simulation's own memory).
pub fn write(
    scene: Option<u32>,
    frame: u64,
    s: &WorldState,
    out: &mut impl Write,
) -> io::Result<()> {
    let mut out = CrcWriter {
        inner: out,
        hasher: crc32fast::Hasher::new(),
    };
    let n = s.fluid.len();
    out.write_all(MAGIC)?;
    out.write_all(&(std::mem::size_of::<Real>() as u32).to_le_bytes())?;
    out.write_all(&scene.unwrap_or(0).to_le_bytes())?;
    out.write_all(&frame.to_le_bytes())?;
    out.write_all(&s.time.to_le_bytes())?;
    for c in [s.steps, s.removed, s.sunk, s.emitted, s.leak_corrections] {
        out.write_all(&c.to_le_bytes())?;
    }
    out.write_all(&(s.nozzle_travel.len() as u64).to_le_bytes())?;
    for t in &s.nozzle_travel {
        out.write_all(&t.to_le_bytes())?;
    }
    out.write_all(&(s.rigid.len() as u64).to_le_bytes())?;
    for r in &s.rigid {
        let q = r.q.to_array();
        for c in
            r.x.to_array()
                .iter()
                .chain(&q)
                .chain(&r.v.to_array())
                .chain(&r.w.to_array())
        {
            out.write_all(&c.to_le_bytes())?;
        }
    }
    let (lo, hi, speed) = s.guards;
    for c in lo.iter().chain(&hi).chain(std::iter::once(&speed)) {
        out.write_all(&c.to_le_bytes())?;
    }
    out.write_all(&[s.has_omega_prev as u8])?;
    out.write_all(&(n as u64).to_le_bytes())?;
    put_vecs(&mut out, &s.fluid.x)?;
    put_vecs(&mut out, &s.fluid.v)?;
    for p in &s.fluid.p {
        out.write_all(&p.to_le_bytes())?;
    }
    put_vecs(&mut out, &s.fluid.omega_prev)?;
    put_vecs(&mut out, &s.fluid.spin)?;
    out.write_all(&s.fluid.next_id.to_le_bytes())?;
    for id in &s.fluid.id {
        out.write_all(&id.to_le_bytes())?;
    }
    put_vecs(&mut out, &s.fluid.psi)?;
    put_vecs(&mut out, &s.fluid.pending)?;
    let crc = out.hasher.finalize();
    out.inner.write_all(&crc.to_le_bytes())
}

impl Checkpoint {
    /// Decodes a checkpoint, verifying its checksum.
    pub fn decode(bytes: &[u8]) -> Result<Self, CheckpointError> {
        let v3 = bytes.len() >= 8 && &bytes[..8] == MAGIC_V3;
        let v4 = bytes.len() >= 8 && &bytes[..8] == MAGIC_V4;
        let v5 = bytes.len() >= 8 && &bytes[..8] == MAGIC_V5;
        let v6 = bytes.len() >= 8 && &bytes[..8] == MAGIC_V6;
        let without_psi = v3 || v4 || v5;
        let older = without_psi || v6;
        if bytes.len() >= 8 && &bytes[..7] == b"RNKCKPT" && &bytes[..8] != MAGIC && !older {
            return Err(CheckpointError::Format(
                "written by an older rankine version; rerun with --force".into(),
            ));
        }
        if bytes.len() < 8 || (&bytes[..8] != MAGIC && !older) {
            return Err(CheckpointError::Format(
                "not a rankine checkpoint (bad magic)".into(),
            ));
        }
        if bytes.len() < 4 + 53 {
            return Err(CheckpointError::Corrupt(format!("{} bytes", bytes.len())));
        }
        let (body, tail) = bytes.split_at(bytes.len() - 4);
        let crc = u32::from_le_bytes(tail.try_into().expect("4 bytes"));
        if crc32fast::hash(body) != crc {
            return Err(CheckpointError::Corrupt("checksum mismatch".into()));
        }
        let mut r = Cursor { b: body, at: 8 };
        let real = r.u32()? as usize;
        if real != std::mem::size_of::<Real>() {
            return Err(CheckpointError::Format(format!(
                "written by a build with {}-byte reals, this build uses {}; resume with the same build",
                real,
                std::mem::size_of::<Real>()
            )));
        }
        let scene = if v3 { None } else { Some(r.u32()?) };
        let frame = r.u64()?;
        let time = f64::from_le_bytes(r.take(8)?.try_into().expect("8"));
        let steps = r.u64()?;
        let removed = r.u64()?;
        let sunk = r.u64()?;
        let emitted = r.u64()?;
        let leak_corrections = r.u64()?;
        let k = r.u64()? as usize;
        if k > 1 << 20 {
            return Err(CheckpointError::Corrupt("nozzle count".into()));
        }
        let nozzle_travel = (0..k)
            .map(|_| r.u64().map(f64::from_bits))
            .collect::<Result<Vec<_>, _>>()?;
        let f = r.u64()? as usize;
        if f > 1 << 20 {
            return Err(CheckpointError::Corrupt("free solid count".into()));
        }
        let mut rigid = Vec::with_capacity(f);
        for _ in 0..f {
            let mut c = [0f64; 13];
            for v in &mut c {
                *v = f64::from_bits(r.u64()?);
            }
            rigid.push(crate::sim::solids::rigid::RigidState {
                x: glam::DVec3::new(c[0], c[1], c[2]),
                q: glam::DQuat::from_xyzw(c[3], c[4], c[5], c[6]),
                v: glam::DVec3::new(c[7], c[8], c[9]),
                w: glam::DVec3::new(c[10], c[11], c[12]),
            });
        }
        let mut g = [0f64; 7];
        for v in &mut g {
            *v = f64::from_bits(r.u64()?);
        }
        let guards = ([g[0], g[1], g[2]], [g[3], g[4], g[5]], g[6]);
        let has_omega_prev = r.take(1)?[0] != 0;
        let n = r.u64()? as usize;
        let x = r.vecs(n)?;
        let v = r.vecs(n)?;
        let p = r.reals(n)?;
        let omega_prev = r.vecs(n)?;
        let spin = r.vecs(n)?;
        let (next_id, id) = if v3 || v4 {
            (n as u32, (0..n as u32).collect())
        } else {
            let next = r.u32()?;
            let ids = (0..n).map(|_| r.u32()).collect::<Result<Vec<_>, _>>()?;
            (next, ids)
        };
        let psi = if without_psi {
            vec![Vec3::ZERO; n]
        } else {
            r.vecs(n)?
        };
        let pending = if older {
            vec![Vec3::ZERO; n]
        } else {
            r.vecs(n)?
        };
        if r.at != body.len() {
            return Err(CheckpointError::Corrupt("trailing bytes".into()));
        }
        Ok(Self {
            scene,
            frame,
            state: WorldState {
                time,
                steps,
                removed,
                sunk,
                emitted,
                leak_corrections,
                nozzle_travel,
                rigid,
                guards,
                has_omega_prev,
                fluid: Fluid {
                    x,
                    v,
                    p,
                    omega_prev,
                    spin,
                    psi,
                    pending,
                    id,
                    next_id,
                },
            },
        })
    }
}

struct Cursor<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], CheckpointError> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.b.len());
        let end = end.ok_or_else(|| CheckpointError::Corrupt("ends early".into()))?;
        let s = &self.b[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u32(&mut self) -> Result<u32, CheckpointError> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().expect("4")))
    }
    fn u64(&mut self) -> Result<u64, CheckpointError> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().expect("8")))
    }
    fn reals(&mut self, n: usize) -> Result<Vec<Real>, CheckpointError> {
        const B: usize = std::mem::size_of::<Real>();
        let s = self.take(
            n.checked_mul(B)
                .ok_or_else(|| CheckpointError::Corrupt("size".into()))?,
        )?;
        Ok(s.chunks_exact(B)
            .map(|c| Real::from_le_bytes(c.try_into().expect("real")))
            .collect())
    }
    fn vecs(&mut self, n: usize) -> Result<Vec<Vec3>, CheckpointError> {
        let r = self.reals(
            n.checked_mul(3)
                .ok_or_else(|| CheckpointError::Corrupt("size".into()))?,
        )?;
        Ok(r.chunks_exact(3)
            .map(|c| Vec3::new(c[0], c[1], c[2]))
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> WorldState {
        let mut fluid = Fluid::default();
        for k in 0..3 {
            fluid.push(Vec3::splat(k as Real), Vec3::new(1.0, 0.0, k as Real));
        }
        fluid.psi[1] = Vec3::new(0.5, -0.25, 2.0);
        fluid.pending[0] = Vec3::new(-3.0, 0.125, 1.0);
        fluid.omega_prev[2] = Vec3::Z;
        WorldState {
            time: 0.5,
            steps: 10,
            has_omega_prev: true,
            fluid,
            ..Default::default()
        }
    }

    /// The vector potential psi of the refinement's potential induction and the pending
    /// dissipated vorticity of `turbulence.interval` survive a checkpoint.
    #[test]
    fn psi_and_pending_round_trip() {
        let s = state();
        let mut bytes = Vec::new();
        write(Some(7), 3, &s, &mut bytes).unwrap();
        let c = Checkpoint::decode(&bytes).unwrap();
        assert_eq!(c.state, s);
        assert_eq!((c.scene, c.frame), (Some(7), 3));
    }

    /// `s` written in the current format with its last `fields` per-particle vector fields cut
    /// off and the magic `magic`: the file an older version wrote.
    fn older_file(s: &WorldState, fields: usize, magic: &[u8; 8]) -> Vec<u8> {
        let mut bytes = Vec::new();
        write(Some(7), 3, s, &mut bytes).unwrap();
        let field_bytes = 3 * s.fluid.len() * std::mem::size_of::<Real>();
        let body_end = bytes.len() - 4 - fields * field_bytes;
        let mut old = bytes[..body_end].to_vec();
        old[..8].copy_from_slice(magic);
        let crc = crc32fast::hash(&old);
        old.extend_from_slice(&crc.to_le_bytes());
        old
    }

    /// A version 6 file (the same without pending) still loads, with pending = 0 and the rest
    /// unchanged.
    #[test]
    fn version_6_loads_with_zero_pending() {
        let s = state();
        let c = Checkpoint::decode(&older_file(&s, 1, MAGIC_V6)).unwrap();
        let mut expected = s.clone();
        expected.fluid.pending = vec![Vec3::ZERO; 3];
        assert_eq!(c.state, expected);
    }

    /// A version 5 file (the same without psi and pending) still loads, with both 0 and the rest
    /// unchanged.
    #[test]
    fn version_5_loads_with_zero_psi() {
        let s = state();
        let c = Checkpoint::decode(&older_file(&s, 2, MAGIC_V5)).unwrap();
        let mut expected = s.clone();
        expected.fluid.psi = vec![Vec3::ZERO; 3];
        expected.fluid.pending = vec![Vec3::ZERO; 3];
        assert_eq!(c.state, expected);
    }
}
