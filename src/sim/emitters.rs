//! Inflow nozzles and outflow sinks.
//!
//! A nozzle emits lattice layers of particles (spacing 2r across the jet). A layer leaves each
//! time the jet has advanced by the layer spacing l = N (2r)^3 / A, with N the sites of a layer
//! and A the nozzle area, so the emitted volume flow N (2r)^3 / (l / u) equals the requested
//! u A exactly on average, whatever the nozzle's shape. A new layer starts where the jet has
//! carried it since it was due (no time aliasing). Particles within two layer spacings of the
//! nozzle plane move with the jet velocity, so the pressure in front of the nozzle cannot push
//! the jet back; sites still occupied by fluid (a flooded nozzle) are skipped and not counted.

use crate::scene::{Emitter, Sink};
use crate::{Real, Vec3};
use glam::DVec3;
use rayon::prelude::*;

/// One nozzle, ready to emit.
#[derive(Clone, Debug)]
pub struct Nozzle {
    center: DVec3,
    dir: DVec3,
    /// Site offsets in the nozzle plane (m).
    sites: Vec<DVec3>,
    /// Layer spacing l (m).
    layer: f64,
    /// Nozzle area A (m^2).
    area: f64,
    speed: f64,
    start: f64,
    stop: f64,
    /// Half extents across the jet (m), for the guided zone.
    half: (DVec3, f64, DVec3, f64),
    circle: Option<f64>,
}

impl Nozzle {
    /// The nozzle of a scene emitter for particle radius `r` (m).
    pub fn new(e: &Emitter, r: f64) -> Self {
        let d = 2.0 * r;
        let (center, direction, speed, start, stop) = match e {
            Emitter::Rectangle(n) => (n.center, n.direction, n.speed, n.start, n.stop),
            Emitter::Circle(n) => (n.center, n.direction, n.speed, n.start, n.stop),
        };
        let dir = DVec3::from_array(direction).normalize();
        let t1 = {
            let h = DVec3::Z.cross(dir);
            if h.length() > 1e-6 {
                h.normalize()
            } else {
                DVec3::X
            }
        };
        let t2 = dir.cross(t1);
        let (sites, area, half, circle) = match e {
            Emitter::Rectangle(n) => {
                let (nw, nh) = (
                    ((n.width / d) + 1e-9).floor().max(1.0) as usize,
                    ((n.height / d) + 1e-9).floor().max(1.0) as usize,
                );
                let mut sites = Vec::with_capacity(nw * nh);
                for j in 0..nh {
                    for i in 0..nw {
                        let a = (i as f64 + 0.5) * d - nw as f64 * d * 0.5;
                        let b = (j as f64 + 0.5) * d - nh as f64 * d * 0.5;
                        sites.push(t1 * a + t2 * b);
                    }
                }
                (
                    sites,
                    n.width * n.height,
                    (t1, 0.5 * n.width, t2, 0.5 * n.height),
                    None,
                )
            }
            Emitter::Circle(n) => {
                let k = (n.radius / d).ceil() as i64 + 1;
                let mut sites = Vec::new();
                for j in -k..=k {
                    for i in -k..=k {
                        let (a, b) = (i as f64 * d, j as f64 * d);
                        if a.hypot(b) <= n.radius - 0.5 * r {
                            sites.push(t1 * a + t2 * b);
                        }
                    }
                }
                (
                    sites,
                    std::f64::consts::PI * n.radius * n.radius,
                    (t1, n.radius, t2, n.radius),
                    Some(n.radius),
                )
            }
        };
        let layer = sites.len() as f64 * d * d * d / area;
        Self {
            center: DVec3::from_array(center),
            dir,
            sites,
            layer,
            area,
            speed,
            start,
            stop: stop.unwrap_or(f64::INFINITY),
            half,
            circle,
        }
    }

    /// Requested volume flow u A (m^3/s) while active.
    pub fn volume_rate(&self) -> f64 {
        self.speed * self.area
    }

    /// Volume requested between times `t0` and `t1` (m^3): u A times the time the nozzle is on.
    pub fn volume_between(&self, t0: f64, t1: f64) -> f64 {
        let on = (t1.min(self.stop) - t0.max(self.start)).max(0.0);
        self.volume_rate() * on
    }

    /// Jet velocity (m/s).
    pub fn velocity(&self) -> Vec3 {
        let v = self.dir * self.speed;
        Vec3::new(v.x as Real, v.y as Real, v.z as Real)
    }

    /// Largest jet speed (m/s).
    pub fn speed(&self) -> f64 {
        self.speed
    }

    /// Bounds of the nozzle and the first layers in front of it (m).
    pub fn bounds(&self) -> (DVec3, DVec3) {
        let (t1, a, t2, b) = self.half;
        let mut lo = DVec3::splat(f64::INFINITY);
        let mut hi = DVec3::splat(f64::NEG_INFINITY);
        for s in [-1.0, 1.0] {
            for u in [-1.0, 1.0] {
                for w in [0.0, 2.0 * self.layer] {
                    let p = self.center + t1 * (s * a) + t2 * (u * b) + self.dir * w;
                    lo = lo.min(p);
                    hi = hi.max(p);
                }
            }
        }
        (lo, hi)
    }

    /// True while the nozzle is on at time `t` (s).
    pub fn active(&self, t: f64) -> bool {
        t >= self.start && t < self.stop
    }

    /// True when `x` is in the guided zone: inside the nozzle's cross-section, up to two layer
    /// spacings in front of its plane.
    pub fn guides(&self, x: Vec3) -> bool {
        let rel = DVec3::new(x.x as f64, x.y as f64, x.z as f64) - self.center;
        let along = rel.dot(self.dir);
        if !(-1e-9..=2.0 * self.layer).contains(&along) {
            return false;
        }
        let (t1, a, t2, b) = self.half;
        let (u, w) = (rel.dot(t1), rel.dot(t2));
        match self.circle {
            Some(r) => u.hypot(w) <= r,
            None => u.abs() <= a && w.abs() <= b,
        }
    }

    /// Advances the jet over the step `t0..t1` (s): `travel` (m, the jet's advance since the last
    /// layer, kept in the checkpoint) grows by the active part of the step times the speed, and
    /// each completed layer spacing emits a layer. Returns the new particles' positions; sites
    /// closer than 1.5 r (m) to a particle of `fluid` are skipped.
    pub fn emit(&self, t0: f64, t1: f64, travel: &mut f64, fluid: &[Vec3], r: f64) -> Vec<Vec3> {
        let active = (t1.min(self.stop) - t0.max(self.start)).max(0.0);
        if active <= 0.0 {
            return Vec::new();
        }
        *travel += self.speed * active;
        let mut out = Vec::new();
        if *travel < self.layer {
            return out;
        }
        let (lo, hi) = self.bounds();
        let pad = DVec3::splat(2.0 * r);
        let (lo, hi) = (lo - pad, hi + pad);
        let near: Vec<DVec3> = fluid
            .par_iter()
            .map(|x| DVec3::new(x.x as f64, x.y as f64, x.z as f64))
            .filter(|p| p.cmpge(lo).all() && p.cmple(hi).all())
            .collect();
        let min2 = (1.5 * r) * (1.5 * r);
        while *travel >= self.layer {
            *travel -= self.layer;
            let origin = self.center + self.dir * *travel;
            for s in &self.sites {
                let p = origin + *s;
                if near.iter().any(|q| (*q - p).length_squared() < min2) {
                    continue;
                }
                out.push(Vec3::new(p.x as Real, p.y as Real, p.z as Real));
            }
        }
        out
    }
}

/// True when `x` lies in the sink.
pub fn in_sink(s: &Sink, x: Vec3) -> bool {
    let Sink::Box(b) = s;
    (0..3).all(|k| (x[k] as f64) >= b.min[k] && (x[k] as f64) <= b.max[k])
}
