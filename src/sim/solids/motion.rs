//! Scripted (kinematic) motion of solids: the pose P(t), a rigid transform from the rest
//! placement to the world, built from the scene's motion segments.
//!
//! Segments apply in order, each to the pose the previous ones produced:
//! P(t) = S_n(t) o ... o S_1(t). Velocities of boundary particles are the time derivative of
//! P(t) x_rest, evaluated by a central difference of the pose over +-[`VELOCITY_DT`]: exact for
//! the linear and quadratic translations and accurate to O(dt^2) otherwise, except within
//! VELOCITY_DT of a segment's start or stop, where it gives the mean of both sides.
//!
//! Keyframed rotations take the shorter way between two keys (slerp): keys more than 180
//! degrees apart turn the other way than the Euler angles suggest; add intermediate keys, or
//! use a `rotate` segment for spinning.

use crate::scene::{Keyframe, MotionSegment};
use glam::{DAffine3, DQuat, DVec3, EulerRot};

/// Half-width of the central difference that gives boundary velocities (s).
pub const VELOCITY_DT: f64 = 1e-5;

/// The motion of one solid.
#[derive(Clone, Debug)]
pub struct Motion {
    segments: Vec<Segment>,
    /// The solid's own centre at rest (m): centre of its bounding box.
    center: DVec3,
}

#[derive(Clone, Debug)]
enum Segment {
    Translate {
        velocity: DVec3,
        acceleration: DVec3,
        start: f64,
        /// Duration (s); infinite when open-ended.
        duration: f64,
    },
    Rotate {
        omega: DVec3,
        pivot: Option<DVec3>,
        start: f64,
        duration: f64,
    },
    Keyframes(Vec<(f64, DVec3, DQuat)>),
}

/// Rotation from Euler angles X, Y, Z in degrees applied in that order (Blender's XYZ Euler).
pub fn euler_xyz_degrees(r: [f64; 3]) -> DQuat {
    let [x, y, z] = r.map(f64::to_radians);
    DQuat::from_euler(EulerRot::ZYX, z, y, x)
}

impl Motion {
    /// The motion of a solid whose rest bounding-box centre is `center` (m); `None` when the
    /// solid does not move.
    pub fn new(segments: &[MotionSegment], center: DVec3) -> Option<Self> {
        if segments.is_empty() {
            return None;
        }
        let segments = segments
            .iter()
            .map(|s| match s {
                MotionSegment::Translate {
                    velocity,
                    acceleration,
                    start,
                    stop,
                    distance,
                } => {
                    let (v, a) = (
                        DVec3::from_array(*velocity),
                        DVec3::from_array(*acceleration),
                    );
                    let mut duration = stop.map_or(f64::INFINITY, |e| e - start);
                    if let Some(d) = distance {
                        duration = duration.min(time_to_travel(v, a, *d));
                    }
                    Segment::Translate {
                        velocity: v,
                        acceleration: a,
                        start: *start,
                        duration,
                    }
                }
                MotionSegment::Rotate {
                    angular_velocity,
                    pivot,
                    start,
                    stop,
                } => Segment::Rotate {
                    omega: DVec3::from_array(*angular_velocity),
                    pivot: pivot.map(DVec3::from_array),
                    start: *start,
                    duration: stop.map_or(f64::INFINITY, |e| e - start),
                },
                MotionSegment::Keyframes { keys } => Segment::Keyframes(
                    keys.iter()
                        .map(|k: &Keyframe| {
                            (
                                k.time,
                                DVec3::from_array(k.translation),
                                euler_xyz_degrees(k.rotation),
                            )
                        })
                        .collect(),
                ),
            })
            .collect();
        Some(Self { segments, center })
    }

    /// The pose P(t) (rest placement -> world) at time `t` (s).
    pub fn pose(&self, t: f64) -> DAffine3 {
        let mut pose = DAffine3::IDENTITY;
        for s in &self.segments {
            let step = match s {
                Segment::Translate {
                    velocity,
                    acceleration,
                    start,
                    duration,
                } => {
                    let tau = (t - start).clamp(0.0, *duration);
                    DAffine3::from_translation(*velocity * tau + *acceleration * (0.5 * tau * tau))
                }
                Segment::Rotate {
                    omega,
                    pivot,
                    start,
                    duration,
                } => {
                    let tau = (t - start).clamp(0.0, *duration);
                    let c = pivot.unwrap_or_else(|| pose.transform_point3(self.center));
                    let angle = omega.length() * tau;
                    if angle == 0.0 {
                        DAffine3::IDENTITY
                    } else {
                        about(c, DQuat::from_axis_angle(omega.normalize(), angle))
                    }
                }
                Segment::Keyframes(keys) => {
                    let (d, q) = interpolate(keys, t);
                    let c = pose.transform_point3(self.center);
                    DAffine3::from_translation(d) * about(c, q)
                }
            };
            pose = step * pose;
        }
        pose
    }

    /// Latest time (s) at which any segment still moves; infinite for open-ended segments.
    pub fn end_time(&self) -> f64 {
        self.segments
            .iter()
            .map(|s| match s {
                Segment::Translate {
                    start, duration, ..
                }
                | Segment::Rotate {
                    start, duration, ..
                } => start + duration,
                Segment::Keyframes(k) => k.last().map_or(0.0, |k| k.0),
            })
            .fold(0.0, f64::max)
    }
}

/// Rotation `q` about the point `c`.
fn about(c: DVec3, q: DQuat) -> DAffine3 {
    DAffine3::from_translation(c) * DAffine3::from_quat(q) * DAffine3::from_translation(-c)
}

/// First time tau at which |v tau + a tau^2 / 2| reaches `distance` (s): scanned in steps of
/// 1 ms up to 1000 s (the distance from the start is not monotone when v opposes a), then
/// bisected; infinite when it is never reached.
fn time_to_travel(v: DVec3, a: DVec3, distance: f64) -> f64 {
    let d = |tau: f64| (v * tau + a * (0.5 * tau * tau)).length();
    let step = 1e-3;
    let Some(k) = (1..=1_000_000u32).find(|&k| d(k as f64 * step) >= distance) else {
        return f64::INFINITY;
    };
    let mut hi = k as f64 * step;
    let mut lo = hi - step;
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if d(mid) < distance {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

/// Catmull-Rom translation and slerped rotation between the two keys around `t`.
fn interpolate(keys: &[(f64, DVec3, DQuat)], t: f64) -> (DVec3, DQuat) {
    let n = keys.len();
    if t <= keys[0].0 {
        return (keys[0].1, keys[0].2);
    }
    if t >= keys[n - 1].0 {
        return (keys[n - 1].1, keys[n - 1].2);
    }
    let k = keys.partition_point(|key| key.0 <= t) - 1;
    let (t0, p1, q1) = keys[k];
    let (t1, p2, q2) = keys[k + 1];
    let dt = t1 - t0;
    let s = (t - t0) / dt;
    // Tangents (m/s) from the neighbouring keys, zero at the ends: the solid starts and stops
    // without a jump in velocity.
    let tangent = |i: usize| {
        if i == 0 || i == n - 1 {
            DVec3::ZERO
        } else {
            (keys[i + 1].1 - keys[i - 1].1) / (keys[i + 1].0 - keys[i - 1].0)
        }
    };
    let (m1, m2) = (tangent(k) * dt, tangent(k + 1) * dt);
    let (s2, s3) = (s * s, s * s * s);
    let p = p1 * (2.0 * s3 - 3.0 * s2 + 1.0)
        + m1 * (s3 - 2.0 * s2 + s)
        + p2 * (-2.0 * s3 + 3.0 * s2)
        + m2 * (s3 - s2);
    (p, q1.slerp(q2, s))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn falling_block_stops_after_its_distance() {
        let seg = MotionSegment::Translate {
            velocity: [0.0; 3],
            acceleration: [0.0, 0.0, -9.81],
            start: 0.5,
            stop: None,
            distance: Some(0.2),
        };
        let m = Motion::new(&[seg], DVec3::ZERO).expect("moves");
        let t_hit = 0.5 + (2.0 * 0.2 / 9.81f64).sqrt();
        assert!((m.end_time() - t_hit).abs() < 1e-9);
        assert_eq!(m.pose(0.4).translation, DVec3::ZERO);
        assert!((m.pose(10.0).translation.z + 0.2).abs() < 1e-9);
    }

    #[test]
    fn rotation_about_own_centre_after_translation() {
        let segs = [
            MotionSegment::Translate {
                velocity: [1.0, 0.0, 0.0],
                acceleration: [0.0; 3],
                start: 0.0,
                stop: Some(1.0),
                distance: None,
            },
            MotionSegment::Rotate {
                angular_velocity: [0.0, 0.0, std::f64::consts::FRAC_PI_2],
                pivot: None,
                start: 1.0,
                stop: Some(2.0),
            },
        ];
        let m = Motion::new(&segs, DVec3::ZERO).expect("moves");
        let p = m.pose(5.0);
        // The centre moved to (1,0,0) and stays there; a point 1 m along x turned to +y.
        assert!((p.transform_point3(DVec3::ZERO) - DVec3::X).length() < 1e-9);
        assert!((p.transform_point3(DVec3::X) - DVec3::new(1.0, 1.0, 0.0)).length() < 1e-9);
    }
}
