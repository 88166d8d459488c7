//! Issue 13: every reader of user files survives damaged input. Real files (shipped scenes, a
//! cache frame, a checkpoint, an OBJ mesh) are mutated deterministically (byte flips,
//! truncation, inserted bytes, numbers replaced by huge ones, lines dropped or repeated) and read
//! back in this process: no case may panic, and no single allocation may exceed what the file
//! size justifies (the largest one a reader asks for is tracked per thread by the allocator
//! below). VDB files, whose reader cannot be bounded in-process, go through the CLI's capped
//! probe (last test).

use crate::common;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::Path;

/// The system allocator, recording the largest single request of the current thread.
struct Tracking;

thread_local! {
    static LARGEST: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Tracking {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = LARGEST.try_with(|m| m.set(m.get().max(layout.size())));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = LARGEST.try_with(|m| m.set(m.get().max(new_size)));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Tracking = Tracking;

/// xorshift64*: a fixed sequence, so every run tries the same cases.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// One mutation of `orig`.
fn mutate(orig: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut b = orig.to_vec();
    for _ in 0..1 + rng.below(4) {
        let at = rng.below(b.len());
        match rng.below(7) {
            0 => b[at] ^= 1 << rng.below(8),
            1 => b[at] = rng.next() as u8,
            2 => b.truncate(at),
            3 => {
                let junk: Vec<u8> = (0..1 + rng.below(16)).map(|_| rng.next() as u8).collect();
                b.splice(at..at, junk);
            }
            4 => {
                // A number becomes a huge one (counts, sizes, coordinates).
                let start = (at..b.len()).find(|&k| b[k].is_ascii_digit());
                if let Some(s) = start {
                    let end = (s..b.len())
                        .find(|&k| !b[k].is_ascii_digit())
                        .unwrap_or(b.len());
                    let huge = [
                        "4294967295",
                        "18446744073709551615",
                        "999999999999",
                        "1e308",
                        "-1",
                    ];
                    b.splice(s..end, huge[rng.below(huge.len())].bytes());
                }
            }
            5 => {
                // Four bytes become a huge little-endian count (binary headers).
                for (k, v) in (0xffff_fff0u32).to_le_bytes().iter().enumerate() {
                    if at + k < b.len() {
                        b[at + k] = *v;
                    }
                }
            }
            _ => {
                // A line dropped or repeated.
                let lines: Vec<&[u8]> = b.split(|&c| c == b'\n').collect();
                let k = rng.below(lines.len());
                let mut out: Vec<&[u8]> = lines.clone();
                if rng.below(2) == 0 {
                    out.remove(k);
                } else {
                    out.insert(k, lines[k]);
                }
                b = out.join(&b'\n');
            }
        }
        if b.is_empty() {
            break;
        }
    }
    b
}

/// Reads `cases` mutations of `orig` with `read`; fails on a panic or on an allocation larger
/// than `factor` times the file plus 16 MB.
fn fuzz(name: &str, orig: &[u8], cases: usize, seed: u64, factor: usize, read: &dyn Fn(&[u8])) {
    let mut rng = Rng(seed);
    for case in 0..cases {
        let bytes = mutate(orig, &mut rng);
        LARGEST.with(|m| m.set(0));
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| read(&bytes)));
        let largest = LARGEST.with(|m| m.get());
        assert!(
            outcome.is_ok(),
            "{name}: case {case} (seed {seed}) panicked"
        );
        let bound = factor * orig.len().max(bytes.len()) + (16 << 20);
        assert!(
            largest <= bound,
            "{name}: case {case} (seed {seed}) allocated {largest} bytes for a {}-byte file",
            bytes.len()
        );
    }
}

fn repo(p: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

#[test]
fn readers_survive_damaged_files() {
    let dir = common::tempdir();
    // Scene files: every shipped scene, parsed and validated.
    for (k, entry) in std::fs::read_dir(repo("scenes")).unwrap().enumerate() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let text = std::fs::read(&path).unwrap();
            fuzz(
                &path.display().to_string(),
                &text,
                150,
                1 + k as u64,
                64,
                &|b| {
                    let _ = rankine::scene::parse(&String::from_utf8_lossy(b), &path);
                },
            );
        }
    }
    // A cache frame and a checkpoint of a small run.
    let scene = common::write(
        dir.path(),
        "s.toml",
        "particle_radius = 0.02\n[output]\nfps = 20\nend_time = 0.05\n\
         [[fluid]]\nshape = \"box\"\nmin = [0, 0, 0]\nmax = [0.2, 0.2, 0.2]\n\
         [[boundary]]\nshape = \"container\"\nmin = [0, 0, 0]\nmax = [0.4, 0.2, 0.3]\n",
    );
    let cache = dir.path().join("cache");
    assert!(common::simulate(&scene, &cache, &[]).status.success());
    let frame = std::fs::read(cache.join("frames/frame_0001.ply")).unwrap();
    fuzz("frame PLY", &frame, 1500, 11, 64, &|b| {
        let _ = rankine::io::ply::read_particles(std::io::Cursor::new(b));
    });
    fuzz("mesh PLY", &frame, 500, 12, 64, &|b| {
        let _ = rankine::io::ply::read_mesh(std::io::Cursor::new(b));
    });
    let checkpoint = std::fs::read(cache.join("checkpoint.bin")).unwrap();
    fuzz("checkpoint", &checkpoint, 1000, 13, 16, &|b| {
        // Half the cases with a fixed-up checksum, so that the decoder sees the damage.
        let mut b = b.to_vec();
        if b.len() > 4 && b[0] % 2 == 0 {
            let n = b.len() - 4;
            let crc = crc32fast::hash(&b[..n]).to_le_bytes();
            b[n..].copy_from_slice(&crc);
        }
        let _ = rankine::cache::checkpoint::Checkpoint::decode(&b);
    });
    // OBJ meshes (through tobj) and the VDB level set (through vdb-rs), read from files.
    let read_file = |name: &'static str, read: fn(&Path)| {
        let path = dir.path().join(name);
        move |b: &[u8]| {
            std::fs::write(&path, b).unwrap();
            read(&path);
        }
    };
    let obj = std::fs::read(repo("scenes/assets/cube_test.obj")).unwrap();
    fuzz(
        "OBJ",
        &obj,
        500,
        14,
        64,
        &read_file("m.obj", |p| {
            let _ = rankine::io::obj_load::load(p);
        }),
    );
    // Other simulators' particles: SPlisHSPlasH's legacy VTK (through vtkio) and BGEO, plain
    // and gzipped (by hand); the gzip case mostly exercises the decoder's refusals.
    let foreign = |name: &str| std::fs::read(repo(&format!("tests/data/foreign/{name}"))).unwrap();
    fuzz("VTK", &foreign("splishsplash_3.vtk"), 500, 15, 64, &|b| {
        let _ = rankine::io::vtk::read_particles(std::io::Cursor::new(b));
    });
    for (seed, name) in [(16, "splishsplash_3.bgeo"), (17, "splishsplash_3.bgeo.gz")] {
        fuzz(name, &foreign(name), 500, seed, 64, &|b| {
            let _ = rankine::io::bgeo::read_particles(std::io::Cursor::new(b));
        });
    }
}

/// VDB files go through vdb-rs, which sizes buffers from counts in the file (4.2 GB for a
/// 211 kB file with five bytes changed), so the CLI reads them first in a memory-capped child
/// (`src/cli/vdb_probe.rs`). Through `rankine simulate`, a damaged level set must end in a
/// refusal naming the file (exit 1), never in an abort, a signal or panic text.
#[test]
fn damaged_vdb_files_are_refused_by_name() {
    let dir = common::tempdir();
    let scene = common::write(
        dir.path(),
        "s.toml",
        "particle_radius = 0.02\n[output]\nend_time = 0.0\n\
         [[fluid]]\nshape = \"box\"\nmin = [0.6, 0.6, 0.6]\nmax = [0.8, 0.8, 0.8]\n\
         [[boundary]]\nshape = \"container\"\nmin = [-1, -1, -1]\nmax = [1, 1, 1]\n\
         [[boundary]]\nshape = \"vdb\"\npath = \"l.vdb\"\n",
    );
    let vdb = std::fs::read(repo("scenes/assets/sphere_level_set.vdb")).unwrap();
    let mut rng = Rng(15);
    let (mut refused, mut read) = (0, 0);
    for case in 0..120 {
        let bytes = mutate(&vdb, &mut rng);
        std::fs::write(dir.path().join("l.vdb"), &bytes).unwrap();
        let o = common::simulate(&scene, &dir.path().join("out"), &["--force"]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            o.status.code() == Some(0) || o.status.code() == Some(1),
            "case {case}: exit {:?}: {err}",
            o.status
        );
        assert!(!err.contains("panicked"), "case {case}: panic text: {err}");
        if o.status.success() {
            read += 1;
        } else {
            assert!(
                err.contains("l.vdb"),
                "case {case}: the refusal does not name the file: {err}"
            );
            refused += 1;
        }
    }
    println!("VDB mutations: {read} read, {refused} refused by name");
    assert!(
        refused > 0,
        "no mutation was refused: the cases do not reach the reader"
    );
}
